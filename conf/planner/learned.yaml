# A learned planner trained by `esk train learner=planner`: instruction + first observation -> subgoals, each with a
# chunk budget (the task's plan template is not read; no privileged state).
name: learned
checkpoint: ???   # a checkpoint dir (model.safetensors + config.json), e.g. outputs/train/.../checkpoint
budgets: true     # the predicted chunk budget per subgoal (false: the loop's chunks_per_subgoal)
threads: 1
