# A learned actor trained by `esk train learner=actor`: no privileged state, its chunks pass R_act like any other.
name: learned
checkpoint: ???   # a checkpoint dir (model.safetensors + config.json), e.g. outputs/train/.../checkpoint
horizon: 16
threads: 1
