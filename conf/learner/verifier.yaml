# The learned verifier (learning/agentic/train.py): the request's observation features + subgoal text (+ the camera
# image with `image`) -> verdict class (done / continue / failure code), trained on the verdicts in traces (the oracle's).
name: verifier
steps: 2000
batch_size: 256
lr: 2.0e-3
weight_decay: 1.0e-4
hidden: 128
layers: 2
text_dim: 32
image: null           # a camera key (e.g. front_close, collected with env.vision=true): a small CNN reads that image too
channels: 32          # image: feature maps (keypoints) of the CNN
shift: 4              # image: random shift augmentation, pixels
eval_fraction: 0.2    # episodes held out
eval_every: 250
checkpoint_every: 500
threads: 1
resume: true
