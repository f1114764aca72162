# The learned scheduler (learning/agentic/train.py, grpo.py): a structured encoding of Ψ -> a decision label, trained
# unmasked on the teacher's decisions (+ unlikelihood on blocked ones); masked to the admissible set when deployed.
# model: mlp (a feature row of Ψ, `layers` x `hidden`) or gru (a GRU of `hidden` units over Ψ's tokens: the last 12
# decisions with their outcomes, then phase, artifacts, admissible set, verification, error, budgets, plan progress).
name: scheduler
model: mlp
emb: 32                 # model=gru: token embedding size
steps: 1500
batch_size: 256
lr: 2.0e-3
weight_decay: 1.0e-4
hidden: 128
layers: 2
eval_fraction: 0.2      # episodes held out
eval_every: 250
checkpoint_every: 500
threads: 1
resume: true
teachers: [rule]        # whose decisions are positives; blocked decisions of any scheduler are negatives
negative_weight: 0.5    # weight of the unlikelihood term on blocked decisions
episodes: null          # cap on training episodes (a deliberately weak SFT model: few traces)
grpo:                   # algo=grpo init=CHECKPOINT
  overrides: ["+experiment=toy"]   # the rollout config, composed as `esk run` composes it
  seeds: [0, 1, 2, 3]   # task conditions (training seeds < 100000); each iteration takes `groups` of them in turn
  groups: 4             # task conditions per iteration
  group_size: 8         # M rollouts of the same seed
  iterations: 20
  epochs: 2             # optimisation passes over each iteration's batch
  lr: 1.0e-3
  clip: 0.2
  kl: 0.02              # β of the KL to the SFT model (0: none)
  mask: false           # roll out unmasked (the guards block what is not admissible) or masked
  temperature: 1.0
  blocked_penalty: 0.5  # times the share of decisions the guards blocked, subtracted from the return
  blocked_advantage: 1.0  # subtracted from the advantage of each blocked decision (per-decision penalty)
  step_penalty: 0.0     # per scheduler decision
  eval_seeds: [100000, 100001, 100002, 100003, 100004, 100005, 100006, 100007]
  eval_every: 5
  workers: 1            # rollout processes: 1 rolls out here; N > 1 on N loky workers (joblib's backend, as
                        # hydra/launcher=local), each keeping its loop warm; -1: every core. Same rollouts either way
