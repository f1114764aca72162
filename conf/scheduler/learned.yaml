# A learned scheduler trained by `esk train learner=scheduler` (SFT, or algo=grpo): Ψ -> a decision.
name: learned
checkpoint: ???   # a checkpoint dir (model.safetensors + config.json)
mask: true        # restrict to the admissible set; false: propose freely, the guards block what is not allowed
sample: false     # sample from the softmax (GRPO rollouts) instead of the most likely decision
temperature: 1.0
threads: 1
