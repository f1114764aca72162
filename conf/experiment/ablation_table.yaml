# @package _global_
# The paper's AgentLoop ablation table (§5.5) over the task suite: 4 ablations × 13 tasks × 20 seeds.
#   esk run +experiment=ablation_table        # resumable: rerun the same command after an interruption
#   esk report multirun/ablation_table/expert # the table, diagnostics, plots, episode pages
# Narrow it like any sweep: `esk run +experiment=ablation_table task=lift_brick,place_brick ablation=full,no_verify`.
# With a learned actor (the tasks it was trained on, the loop calibrated for it, and for w/o Subtask an actor
# trained with learner.conditioning=task):
#   esk run +experiment=ablation_table actor=learned actor.checkpoint=D/checkpoint \
#       actor.task_checkpoint=T/checkpoint calibration=learned_suite task=reach_site,lift_brick,… seed=100000
#   esk report multirun/ablation_table/expert multirun/ablation_table/learned   # the two tables side by side
# Each actor gets its own sweep dir (multirun/ablation_table/<actor.name>); for a second checkpoint of the same
# actor, or other seeds, pass hydra.sweep.dir=… so that tables of different agents never share a dir.
hydra:
  mode: MULTIRUN
  sweep:
    dir: multirun/ablation_table/${actor.name}
  sweeper:
    params:
      task: reach_site,lift_brick,place_brick,place_cradle,lift_large_box,stack_2_bricks,put_box_in_zone,stack_two_boxes,stack_three_boxes,sort_by_color,box_in_bin,return_box,cued_zone
      ablation: full,no_verify,no_subtask,one_chunk
run:
  episodes: 20
  progress: false
  trace:
    values: false   # summaries are enough for the table; keep the sweep dir small
