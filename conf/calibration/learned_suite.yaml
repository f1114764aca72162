# @package _global_
# The loop calibrated for the suite's learned actor (model D: `esk train data=ds/suite2 learner.steps=30000`, the 11
# tasks it was trained on). `calibration=learned_suite`; the default, no calibration, is the loop as it fits the
# scripted expert.
#
# How it was chosen: on training seeds 0–9 only (the demonstrations were collected on seeds < 100000; evaluation
# uses 100000+), 11 tasks × 10 episodes per candidate, with benchmarks/learning_eval.py --start 0
# (benchmarks/results/learning_features_suite_calibration.md): a spent chunk budget skipping the subgoal, 4
# chunks per subgoal (skip_on_budget_4) 90.0% macro (lowest task 50%); the same with the oracle's tolerances
# widened (skip4_tol_wide) 90.9% (lowest 60%); that and a missed grasp re-approaching 90.9% (lowest 60%). The tie
# went to the simpler skip4_tol_wide, which is this file.
#
# The ablation defines its row: where an ablation sets the same thing (w/o Verify and one chunk judge with the
# schedule verifier, which has no tolerances; w/o Verify lifts the per-subgoal chunk budget to the episode's),
# the ablation wins. The calibration slot comes before `ablation` in conf/config.yaml for that.
defaults:
  - override /verifier: oracle_learned_suite   # the oracle with widened tolerances
calibration:
  name: learned_suite
loop:
  budgets:
    chunks_per_subgoal: 4          # the learned actor's chunks per subgoal (the expert's loop: 6)
  skills:
    recover:
      params:
        strategies:
          budget_exhausted: skip   # a subgoal whose chunk budget is spent is skipped, not retried from scratch
