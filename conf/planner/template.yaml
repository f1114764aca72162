# The task's plan template is the plan. budgets: chunk budget per subgoal verb (or full subgoal text), a mapping or
# the budgets.json `esk train learner=planner data=RUN_DIR` writes (estimated from the demonstrations' chunk counts);
# null: every subgoal gets the loop's chunks_per_subgoal.
name: template
budgets: null
