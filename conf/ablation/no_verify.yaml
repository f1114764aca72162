# @package _global_
# w/o Verify (paper §5.5): same subgoal sequence and total action budget, predetermined chunks per subgoal,
# no intermediate outcome is checked (so nothing is ever recovered). The schedule alone bounds the chunks
# of a subgoal, so the per-subgoal chunk budget is lifted to the episode's.
defaults:
  - override /verifier: schedule
ablation:
  name: no_verify
loop:
  budgets:
    chunks_per_subgoal: 64
