# @package _global_
# The full loop: subgoal-conditioned chunks, verification after every chunk, continuation within budget.
ablation:
  name: full
