# A learned actor trained by `esk train learner=actor`: no privileged state, its chunks pass R_act like any other.
name: learned
checkpoint: ???        # a checkpoint dir (model.safetensors + config.json), e.g. outputs/train/.../checkpoint
task_checkpoint: null  # the w/o Subtask actor: one trained with learner.conditioning=task (ablation=no_subtask loads it)
# What the loop tells the actor, read from the execute skill (ablation=no_subtask sets task): with task, the actor
# loads task_checkpoint (or checkpoint, if that one was trained on the instruction only); a subgoal-trained
# checkpoint is never given instruction-only requests.
conditioning: ${oc.select:loop.skills.execute_chunk.params.conditioning,subgoal}
horizon: 16
threads: 1
goal_verbs: null     # a hand-goal actor (learner.waypoint): {verb: [arm, fingers]} that follow the goal; null: learning/goal.py's GOAL_VERBS
