# @package _global_
# The loop calibrated for a hand-goal actor (`esk train learner.waypoint=16`, learning/goal.py):
# `calibration=learned_goal`. It is `learned_suite` (4 chunks per subgoal, a spent budget skipped, the oracle's
# tolerances widened) plus where the actor follows its goal: the arm on approach, descend and grasp, the fingers
# (to the pre-shape) on approach and descend; every other verb, and the fingers of a grasp, act with the chunk.
#
# How it was chosen: on training-side seeds 6000–6049 of place_brick only (disjoint from the demonstrations'
# seeds and from the evaluation seeds 100000+), with a place_brick-only goal model (P16f: learner.tasks=[place_brick],
# 10,000 steps): the goal for every verb, arm and fingers, 27/50; the arm on approach, descend and grasp 38/50;
# that and the fingers on approach and descend 39/50 (benchmarks/results/learning_features_goal_P.md).
defaults:
  - learned_suite
  - _self_
calibration:
  name: learned_goal
actor:
  goal_verbs:
    approach: [arm, fingers]
    descend: [arm, fingers]
    grasp: [arm]
