# @package _global_
# One chunk/subtask (paper §5.5): the subgoal sequence is kept, each subgoal gets exactly one chunk of
# 32 steps, and nothing is retried.
defaults:
  - override /verifier: schedule
ablation:
  name: one_chunk
verifier:
  chunks: null      # null, not {}: Hydra merges a mapping into schedule.yaml's per-verb table, null replaces it
  default: 1
  fill: false
loop:
  skills:
    execute_chunk:
      params: {horizon: 32}
