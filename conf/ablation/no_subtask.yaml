# @package _global_
# w/o Subtask (paper §5.5): same budget and verification, but every chunk is conditioned on the whole-task
# instruction only — the actor is never told the active subgoal.
ablation:
  name: no_subtask
loop:
  skills:
    execute_chunk:
      params: {conditioning: task}
