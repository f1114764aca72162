# @package _global_
# The toy world end to end, no simulator: `esk run +experiment=toy` (or task=toy_sort env=toy).
defaults:
  - override /task: toy_pick
  - override /env: toy
actor:
  horizon: 8
