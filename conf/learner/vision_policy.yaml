# The vision policy (learning/vision_policy.py): a vision actor's pose estimate from pixels, read by the features
# actor's head. `perception` is a `learner=vision_actor` checkpoint (trained with aux_weight > 0); its weights are
# copied into this checkpoint. The head trains on the frozen perception's estimates of the training frames, plus
# `noise_copies - 1` noisy copies (pose_noise metres, yaw_noise radians) so it tolerates the errors of unseen frames.
# Train on the same camera dataset as the perception; deploy like any vision actor (`env.vision=true`, `actor=learned`).
# `waypoint: 16` (from conf/learner/actor.yaml, default 0) adds the hand goal, relative to the perception's estimate.
defaults:
  - actor
  - _self_
kind: vision_policy
perception: ???       # DIR/checkpoint of `esk train learner=vision_actor`
steps: 8000
pose_noise: 0.003
yaw_noise: 0.05
outlier_fraction: 0.0   # a share of the noisy rows gets outlier_noise (metres) instead, and 4x the yaw noise
outlier_noise: 0.03
noise_copies: 4
estimate_cache: null    # a dir: the perception's estimates of each episode are kept there (keyed by the perception's
                        # weights and the episode's trajectory), so a retrain estimates only episodes it has not seen
