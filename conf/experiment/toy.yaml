# @package _global_
# The toy world end to end, no simulator: `esk run +experiment=toy`.
defaults:
  - override /task: toy_pick
  - override /env: toy
  - override /actor: toy_expert
  - override /verifier: toy_oracle
