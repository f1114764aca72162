# The vision actor (learning/vision_train.py): camera image + proprioception + subgoal text, no object poses. A small
# CNN whose feature maps are FiLM-conditioned on the subgoal's words -> spatial-softmax keypoints -> an MLP that emits
# an action chunk. An auxiliary head predicts the subgoal object's pose (world frame) from the keypoints alone: its
# targets are the true poses a vision collection records (`privileged.*` columns), used in training only.
# Collect with `env.vision=true env.image_size=128`; deploy with the same env settings and `actor=learned`.
defaults:
  - actor
  - _self_
kind: vision
steps: 4000          # V2 in benchmarks/results/learning_vision.md (20 min on the loaded 2-core machine)
batch_size: 64
lr: 1.0e-3
cameras: null         # dataset video keys (front_close, ...); null: every camera in the dataset
crop: [32, 16, 96, 96]  # [top, left, height, width] of the image the network sees: the workspace of a 128x128 front_close
shift: 4              # random-shift augmentation, pixels a side (training only)
channels: 16
keypoints: 32
hidden: 512
text_dim: 64
aux_weight: 1.0       # weight of the auxiliary pose loss (0: none)
target: true          # the auxiliary head also estimates the subgoal's target position (the zone of `carry box to zone`);
                      # a vision policy on this perception fills its target slot with it (false: the object only)
query: subgoal        # what the text the feature maps are conditioned on names: the subgoal (an actor, and a perception);
                      # entity: one entity's name, asked about each in turn (a perception for learner=vision_policy only)
frame_stride: 1       # k > 1: train on every k-th frame of each episode only (memory: two cameras' decoded 104x104 crops
                      # take 65 KB a frame, 9.7 GB for 157k frames; neighbouring frames are near-duplicates)
memory_frames: 4      # query=entity: a memory name (the dataset's `memory`: cued_zone, box_start) is trained and evaluated
                      # on each episode's first k frames only, kept whatever the stride (deployed, it is asked of the
                      # first frame; cued_zone's cue is lit for 8 steps): k at most the steps the cue is lit
eval_every: 500
checkpoint_every: 250
eval_rows: 1024       # held-out frames per evaluation
