# The learned planner (learning/agentic/planner.py): instruction words (GRU) + first observation (MLP) -> a GRU decoder
# writing the plan word by word, regressing each subgoal's log chunk budget. Also writes OUT/budgets.json: chunks per
# subgoal verb seen in the demonstrations (the `quantile` of the counts + `slack`), for planner=template planner.budgets=….
name: planner
steps: 600
batch_size: 64
lr: 3.0e-3
weight_decay: 1.0e-4
hidden: 64
emb: 32
budget_weight: 1.0
eval_fraction: 0.2      # episodes held out
eval_every: 100
checkpoint_every: 200
threads: 1
resume: true
quantile: 0.95          # budgets.json: this quantile of the chunks a subgoal verb took in successful demonstrations
slack: 1                # ... plus this many chunks
successes_only: true
