# @package _global_
# w/o Verify (paper §5.5): same subgoal sequence and total action budget, predetermined chunks per subgoal,
# no intermediate outcome is checked (so nothing is ever recovered).
defaults:
  - override /verifier: schedule
ablation:
  name: no_verify
