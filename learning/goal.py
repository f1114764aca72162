"""The hand goal (``learner.waypoint=K``): the actor predicts where the pinch site will be K frames on, and a
resolved-rate controller drives the arm there (and the fingers to their angles, where told).

Label of a frame, never past the last frame of the frame's subgoal segment:

- the pinch position K frames later in the demonstration, relative to where the subgoal is about now (its
  target where it names one, else its object, else the hand: :func:`learning.features.anchor_offset`):
  ``descend brick`` ends 2 mm over the brick in nearly every demonstration, a constant offset, where relative to
  the hand it is a difference of two numbers the network must get to the millimetre;
- the pinch orientation at the segment's end (where the subgoal leaves the hand, which the controller turns to
  faster than the expert's wrist): its approach axis (z) and its closing axis (x) up to sign, as the six entries
  of ``x xᵀ``. A three-finger grasp turned half a turn about its approach axis is the same grasp, and the
  demonstrations hold both (the expert turns the wrist the shorter way): a label with the sign would make the
  regression average a quarter turn left with a quarter turn right. The goal takes the sign nearer the hand's
  closing axis now;
- with ``learner.goal_frame=object``, on a subgoal that names an object and a target (carry, lower: the object is
  in the hand) the position is relative to the target *minus the object's offset from the pinch*: the label is then
  where the held object goes relative to the target (for a rigid grip), and the deployed goal moves the hand by where
  the object must go, whatever the grip's offset (the expert plans its carry the same way). With ``pinch`` (the
  default) it is where the pinch goes, and a grip that holds the box a centimetre off the demonstrations' carries
  that centimetre to the target;
- the finger angles at the segment's end (the pre-shape an approach ends in), which the fingers are driven to
  as the expert drives them (:func:`policies.kinematics.finger_rates`). A squeeze is no angle to reach, so where
  the fingers grip the actor keeps the chunk's finger commands (``actor.goal_verbs``, :data:`GOAL_VERBS`).

The controller is :class:`policies.kinematics.ArmPlanner` on the robot's own kinematic model
(``env.robot_model()``: what a real arm's URDF gives), started from the request's proprioception (joint
angles from their sin/cos readings, joint rates, finger angles). It never reads the simulator's state: no
object pose, no ``world``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from engine import ConfigError

#: The goal's label as this module writes it (``goal_version`` in a checkpoint's config): a checkpoint of another
#: version would be read with the wrong anchor, so it is refused.
VERSION = 2
#: Numbers of a goal: position difference (3), approach axis (3), the closing axis's outer product (6), fingers (3).
GOAL_DIM = 15
#: Where the actor follows its goal (``actor.goal_verbs``, null: this): the arm on the verbs that take the hand to a
#: pose (approach, descend, grasp, lift, carry, lower), the fingers to the pre-shape on approach and descend; every
#: other verb, and the fingers of a grip, act with the chunk. Chosen on place_brick's training-side seeds 6000–6049
#: (benchmarks/results/learning_features_goal_P.md): arm and fingers on every verb 0/50 (a grip is a squeeze, not an
#: angle to reach: the brick drops), the arm on approach, descend and grasp 38/50, this 41/50.
GOAL_VERBS: dict[str, tuple[str, ...]] = {
    "approach": ("arm", "fingers"),
    "descend": ("arm", "fingers"),
    **{verb: ("arm",) for verb in ("grasp", "lift", "carry", "lower")},
}
#: What the position of a goal is relative to (``learner.goal_frame``, :func:`learning.features.anchor_offset`).
FRAMES = ("pinch", "object")
PINCH_POS, PINCH_RMAT = "jaco_arm/jaco_hand/pinch_site_pos", "jaco_arm/jaco_hand/pinch_site_rmat"
ARM_POS, ARM_VEL, FINGER_POS = "jaco_arm/joints_pos", "jaco_arm/joints_vel", "jaco_arm/jaco_hand/joints_pos"
_UPPER = np.triu_indices(3)


def goal_frame(learner: Mapping[str, Any]) -> str:
    """``learner.goal_frame``, checked."""
    frame = str(learner.get("goal_frame") or "pinch")
    if frame not in FRAMES:
        raise ConfigError("learner.goal_frame", f"{frame!r} is not one of {', '.join(FRAMES)}")
    return frame


def goal_labels(
    hand: Mapping[str, np.ndarray], segment_end: np.ndarray, rows: np.ndarray, lookahead: int, anchor: np.ndarray
) -> np.ndarray:
    """(B, 15) hand goals of ``rows`` from the frames' ``hand`` readings (:data:`PINCH_POS`, :data:`PINCH_RMAT`,
    :data:`FINGER_POS` columns): the position ``lookahead`` frames on (clamped to the row's segment) relative to
    ``anchor`` (B, 3: the offset from the pinch now of where the subgoal is about, :func:`learning.features.anchor_offset`); the
    orientation and the fingers at the segment's end."""
    pinch_pos, pinch_rmat = hand[PINCH_POS], hand[PINCH_RMAT]
    end = segment_end[rows] - 1
    then = np.minimum(rows + int(lookahead), end)
    r = pinch_rmat[end].reshape(-1, 3, 3)  # columns: the site's axes in the world
    x, z = r[:, :, 0], r[:, :, 2]
    xx = (x[:, :, None] * x[:, None, :])[:, _UPPER[0], _UPPER[1]]
    fingers = hand[FINGER_POS][end]
    return np.concatenate([pinch_pos[then] - pinch_pos[rows] - anchor, z, xx, fingers], axis=1).astype(np.float32)


def goal_pose(goal: np.ndarray, pinch_pos: np.ndarray, pinch_rmat: np.ndarray, anchor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(position, rotation) in the world of one predicted goal, from the hand's pose now and the anchor's offset."""
    z = goal[3:6] / max(float(np.linalg.norm(goal[3:6])), 1e-9)
    xx = np.zeros((3, 3))
    xx[_UPPER] = goal[6:12]
    xx = xx + np.triu(xx, 1).T
    x = np.linalg.eigh(xx)[1][:, -1]
    x = x - z * float(z @ x)
    x = x / max(float(np.linalg.norm(x)), 1e-9)
    if float(x @ pinch_rmat[:, 0]) < 0.0:  # the half turn nearer the hand's closing axis now
        x = -x
    return pinch_pos + anchor + goal[:3], np.stack([x, np.cross(z, x), z], axis=1)


class GoalController:
    """Arm joint-rate and finger commands that take the hand to a goal, from proprioception only."""

    def __init__(self, robot: Any) -> None:
        from policies.kinematics import ArmPlanner

        self.planner = ArmPlanner(robot)

    def finger_chunk(self, obs: Mapping[str, Any], goal: np.ndarray, horizon: int) -> np.ndarray:
        """(horizon, 3) finger commands toward the goal's finger angles."""
        from policies.kinematics import finger_rates

        return finger_rates(np.asarray(obs[FINGER_POS], dtype=np.float64).reshape(-1), goal[12:15], horizon, self.planner.robot.control_dt)

    def arm_chunk(self, obs: Mapping[str, Any], goal: np.ndarray, anchor: np.ndarray, horizon: int) -> np.ndarray:
        """(horizon, 6) arm commands toward the goal predicted for this observation (``anchor``: as in training)."""
        from policies.kinematics import Waypoint

        sincos = np.asarray(obs[ARM_POS], dtype=np.float64).reshape(-1, 2)
        arm_qpos = np.arctan2(sincos[:, 0], sincos[:, 1])
        pinch = np.asarray(obs[PINCH_POS], dtype=np.float64).reshape(3)
        rmat = np.asarray(obs[PINCH_RMAT], dtype=np.float64).reshape(3, 3)
        pos, rot = goal_pose(np.asarray(goal, dtype=np.float64), pinch, rmat, np.asarray(anchor, dtype=np.float64))
        return self.planner.plan(
            arm_qpos,
            np.asarray(obs[FINGER_POS], dtype=np.float64).reshape(-1),
            [Waypoint(pos, rot, tol=0.003)],
            horizon,
            arm_qvel=np.asarray(obs[ARM_VEL], dtype=np.float64).reshape(-1),
        )
