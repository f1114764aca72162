"""The scripted expert: a subgoal-conditioned actor that plans each chunk open-loop from privileged state.

At chunk start the expert reads the world snapshot, picks a motion for the active subgoal
(:mod:`policies.behaviours`: waypoints for the pinch site and a finger command), and integrates
resolved-rate control over the chunk on a scratch copy of the arm's kinematics (:mod:`policies.kinematics`).
The chunk is fixed before execution; the real environment is never stepped here. Without a subgoal
(task-level conditioning) it infers the stage from the world state and the plan (:mod:`policies.stages`).
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from engine.registry import PLAN_VERBS
from engine.types import ActRequest, Subgoal
from policies import geometry as geo
from policies.behaviours import CLOSE, GRIP, SQUEEZE, Motion, nudge_away
from policies.grasping import GAP_PER_CLOSURE, MIN_CLEARANCE, OPEN_GAP
from policies.kinematics import FINGER_SPEED, ArmPlanner, Waypoint, finger_rates
from policies.stages import StageTracker

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())

#: Velocity target of fingers 2 and 3 while gripping: the servo (gain 10) then pushes with 0.5 of its 1.0.
PAIR_GRIP = 0.05
#: Hand turns (rad) tried for a nudge, relative to the object's grasp axis nearest the hand's.
NUDGE_TURNS = (0.0, np.pi, np.pi / 2, -np.pi / 2)


class ScriptedExpert:
    """``engine.runtime.components.Actor`` that solves the manipulation suite from privileged state.

    ``env`` is the :class:`envs.dm_env.ManipulationEnv` whose compiled model the expert plans on;
    ``horizon_default`` is used when a request asks for a non-positive horizon.
    """

    needs_world = True

    def __init__(self, env: Any, *, horizon_default: int = 16) -> None:
        self.env = env
        self.horizon_default = int(horizon_default)
        self.params = geo.Params(**env.spec.expert.model_dump())
        self._planner = ArmPlanner(env.robot_model())
        self._stages = StageTracker(self.params)
        self._bounds = (env.action_spec.minimum, env.action_spec.maximum)

    def available(self) -> bool:
        """Always ready (no weights, no server)."""
        return True

    def act(self, request: ActRequest) -> np.ndarray:
        """An ``(H, 9)`` chunk for the request's subgoal (or the inferred one when it is ``None``)."""
        world = request.world if request.world is not None else self.env.world()
        horizon = request.horizon if request.horizon > 0 else self.horizon_default
        subgoal = request.subgoal
        if subgoal is None:
            plan = request.plan or tuple(Subgoal.parse(t) for t in self.env.plan_template)
            subgoal = self._stages.current(world, plan)
        motion = self.motion(world, subgoal)
        return self._chunk(world, motion, horizon)

    def motion(self, world: Any, subgoal: Subgoal) -> Motion:
        """The motion the expert would execute for ``subgoal`` in ``world``."""
        behaviour = PLAN_VERBS.get(subgoal.verb) if subgoal.verb in PLAN_VERBS else None
        if behaviour is None:
            raise ValueError(f"the scripted expert has no behaviour for verb '{subgoal.verb}'")
        motion = behaviour(world, subgoal, self.params)
        if motion.nudging:
            # The first press turn (least turn from the hand's) whose closed hand keeps clear of the neighbour.
            options = [nudge_away(world, subgoal, self.params, turn) for turn in NUDGE_TURNS]
            clear = [m for m in options if m.clearance >= MIN_CLEARANCE]
            motion = clear[0] if clear else max(options, key=lambda m: m.clearance)
        return motion

    def _chunk(self, world: Any, motion: Motion, horizon: int) -> np.ndarray:
        chunk = np.zeros((horizon, 9))
        if motion.waypoints:
            chunk[:, :6] = self._planner.plan(
                world.arm_qpos, world.finger_qpos, motion.waypoints, horizon, lin_speed=motion.speed, arm_qvel=world.arm_qvel
            )
        else:
            hold = Waypoint(world.pinch_pos, world.pinch_rmat)
            chunk[:, :6] = self._planner.plan(world.arm_qpos, world.finger_qpos, [hold], horizon, arm_qvel=world.arm_qvel)
        chunk[:, 6:] = self._finger_commands(world, motion, horizon)
        arrival = self._planner.arrival
        if motion.then_after is not None and self._planner.passed:
            arrival = self._planner.passed[motion.then_after]
        if motion.then is not None and arrival is not None and arrival + 1 < horizon:
            chunk[arrival + 1 :, 6:] = self._finger_commands(world, motion.then, horizon - arrival - 1)
        return np.clip(chunk, *self._bounds)

    def _finger_commands(self, world: Any, motion: Motion, horizon: int) -> np.ndarray:
        if motion.closure is not None:
            return self._fingers(world, motion.closure, horizon)
        if motion.finger not in (GRIP, SQUEEZE):
            return np.full((horizon, 3), float(motion.finger))
        out = np.tile([CLOSE, PAIR_GRIP, PAIR_GRIP], (horizon, 1))
        if motion.finger == SQUEEZE and world.held is None:
            lo, hi = self.env.robot_model().finger_range
            contact = lo + (hi - lo) * float(np.clip((OPEN_GAP - motion.half) / GAP_PER_CLOSURE, 0.0, 1.0))
            fast = int(np.ceil(max(contact - float(np.min(world.finger_qpos[1:])), 0.0) / (FINGER_SPEED * 0.04))) + 3
            out[:fast, 1:] = CLOSE
        return out

    def _fingers(self, world: Any, closure: Any, horizon: int) -> np.ndarray:
        """Finger velocity commands toward ``closure``, integrated with the fingers' effective speed."""
        lo, hi = self.env.robot_model().finger_range
        return finger_rates(world.finger_qpos, lo + np.asarray(closure, dtype=float) * (hi - lo), horizon)
