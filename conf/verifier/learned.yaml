# A learned verifier trained by `esk train learner=verifier`: the request's observation, subgoal text, index and
# chunks spent -> done / continue / failure code (no privileged state).
name: learned
checkpoint: ???   # a checkpoint dir (model.safetensors + config.json), e.g. outputs/train/.../checkpoint
threads: 1
