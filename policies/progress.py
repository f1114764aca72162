"""Progress toward the active subgoal, measured per chunk: the distance from the pinch site to where the
scripted expert's motion for that subgoal ends (its last waypoint).

:class:`ProgressMeter` turns the history into failure codes a recovery can act on, with evidence:

- ``unreachable`` — the target is out of the arm's reach (inverse kinematics on the task's own model,
  :mod:`envs.reach`), evidence: target, IK residual, distance;
- ``no_progress`` — ``patience`` chunks in a row without getting ``min_gain`` closer than the best so far,
  evidence: distance, best, trend (the last distances, m).

Verbs that only move the fingers (grasp, release) have no distance; their budget is the oracle's
``max_chunks``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

NO_PROGRESS = "no_progress"
UNREACHABLE = "unreachable"
#: Metres of progress one radian of wrist turn still to do counts for.
TURN_WEIGHT = 0.05


@dataclass
class _Attempt:
    key: tuple[Any, ...]
    distances: list[float] = field(default_factory=list)
    best: float = float("inf")  # best distance + TURN_WEIGHT * turn so far
    stalled: int = 0
    reach_checked: bool = False
    goal: Any = None  # (position, rotation) the expert's motion ends at, computed once per attempt


class ProgressMeter:
    """Per-chunk progress of one subgoal attempt (a new subgoal, or fewer chunks than before, starts over)."""

    def __init__(self, *, patience: int = 4, min_gain: float = 0.005, reach: Any = None) -> None:
        self.patience, self.min_gain, self.reach = int(patience), float(min_gain), reach
        self._attempt: _Attempt | None = None

    def reset(self) -> None:
        """New episode."""
        self._attempt = None

    def target(self, world: Any, subgoal: Any, params: Any) -> tuple[np.ndarray, np.ndarray | None] | None:
        """Where (and how turned) the expert's motion for ``subgoal`` takes the pinch site now (None: nowhere)."""
        from engine.registry import PLAN_VERBS

        if subgoal.verb not in PLAN_VERBS or not PLAN_VERBS.entry(subgoal.verb).meta["moves"]:  # progress is a pinch-site distance
            return None
        try:
            motion = PLAN_VERBS.get(subgoal.verb)(world, subgoal, params)
        except (KeyError, ValueError, IndexError):
            return None
        if not motion.waypoints:
            return None
        last = motion.waypoints[-1]
        return np.array(last.pos, dtype=float), last.rot

    def update(self, world: Any, subgoal: Any, params: Any, index: int, chunks: int) -> tuple[str | None, dict[str, Any]]:
        """Fold in the world after the latest chunk; return ``(failure code or None, evidence)``."""
        key = (index, subgoal.text)
        attempt = self._attempt
        if attempt is None or attempt.key != key or chunks - 1 < len(attempt.distances):
            attempt = self._attempt = _Attempt(key)
        if chunks < 2:  # most subgoals are done in one chunk: measure from the second on (the target costs ~40 ms)
            return None, {}
        if attempt.goal is None:
            attempt.goal = self.target(world, subgoal, params) or ()
        if not attempt.goal:
            return None, {}
        goal, rot = attempt.goal
        distance = float(np.linalg.norm(np.asarray(world.pinch_pos) - goal))
        turn = _angle(world.pinch_rmat, rot) if rot is not None else 0.0
        # a wrist turn is progress too: 5 cm of distance per radian still to turn
        score = distance + TURN_WEIGHT * turn
        attempt.distances.append(distance)
        evidence = {"distance": round(distance, 4), "turn": round(turn, 3), "target": [round(float(v), 4) for v in goal]}
        if not attempt.reach_checked and self.reach is not None:
            attempt.reach_checked = True
            residual = float(self.reach.error(goal, start=world.arm_qpos))
            if residual > self.reach_tolerance:
                return UNREACHABLE, {**evidence, "residual": round(residual, 4)}
        if score < attempt.best - self.min_gain:
            attempt.best, attempt.stalled = score, 0
        else:
            attempt.stalled += 1
        evidence.update(best=round(min(attempt.distances), 4), trend=[round(d, 4) for d in attempt.distances[-(self.patience + 1) :]])
        if attempt.stalled >= self.patience:
            return NO_PROGRESS, evidence
        return None, evidence

    @property
    def reach_tolerance(self) -> float:
        """IK residual (m) above which a target is unreachable."""
        from envs.reach import TOLERANCE

        return TOLERANCE


def _angle(a: Any, b: Any) -> float:
    """Rotation angle (rad) between two rotation matrices."""
    cos = (np.trace(np.asarray(b).T @ np.asarray(a)) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))
