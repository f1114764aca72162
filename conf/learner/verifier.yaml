# The learned verifier (learning/agentic/train.py): the request's observation features + subgoal text -> verdict
# class (done / continue / failure code), trained on the verdicts in traces (the oracle's, when collected with it).
name: verifier
steps: 2000
batch_size: 256
lr: 2.0e-3
weight_decay: 1.0e-4
hidden: 128
layers: 2
text_dim: 32
eval_fraction: 0.2    # episodes held out
eval_every: 250
checkpoint_every: 500
threads: 1
resume: true
