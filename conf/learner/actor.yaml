# The features actor (learning/train.py): an MLP over request features relative to the hand, conditioned on the
# subgoal text (a small text encoder trained here) and the task name, predicting a chunk of actions (ACT-style).
name: actor
kind: features
steps: 30000
batch_size: 256
lr: 1.0e-3
weight_decay: 1.0e-4
hidden: 512
layers: 3
text_dim: 64
chunk: 16             # actions per predicted chunk; labels are cut at the subgoal boundary (masked L1)
eval_fraction: 0.05   # episodes held out for the eval loss
eval_every: 1000
checkpoint_every: 2000
threads: 1            # torch CPU threads (2 threads were 3.5x slower per step on a loaded 2-core machine)
waypoint: 0           # K > 0: also predict the hand's pose K frames on, and drive the arm there (learning/goal.py)
goal_frame: pinch     # pinch | object: on carry and lower, where the held object goes (relative to the target) instead
conditioning: subgoal  # subgoal | task (the w/o Subtask ablation: the actor is told only the instruction)
successes_only: true  # failed episodes stay in the dataset, flagged; train on successes
relabelled: true      # DAgger episodes (esk collect collect.teacher=expert): train on the teacher's frames, whatever the outcome
tasks: null           # a list of task names to keep, or null for all
episodes_per_task: null  # cap (data scaling: 50 / 200 / 500)
balance: null         # null: batches drawn uniformly over the training frames; task: each task an equal share
resume: true          # a rerun in the same dir continues from its checkpoint
