"""Can the arm put its pinch site there, pointing down? Inverse kinematics on the task's own compiled model.

:func:`reach_error` solves damped-least-squares IK on a scratch ``MjData`` (joint limits respected) from a
few start postures and returns the smallest residual distance (m). Used at reset on every sampled placement
and target (:mod:`envs.physical`), and by ``python -m envs.gen_reach`` to tabulate the arm's reach for
``esk check``, which must not import MuJoCo.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import mujoco
import numpy as np

#: A target counts as reachable when the IK residual is below this (m); the expert converges to ~2 mm.
TOLERANCE = 0.01
#: Start postures (joint angles of the six arm joints) the solver tries, the first being the model's qpos0.
_SEEDS = (None, (0.0, 3.4, 1.2, 0.0, 1.0, 0.0), (0.0, 2.6, 0.6, 0.0, 1.6, 0.0))


class ReachSolver:
    """IK for the pinch site of one compiled model (``robot`` is :class:`envs.dm_env.RobotModel`)."""

    def __init__(self, robot: Any, *, start: Any = None, iterations: int = 120, damping: float = 0.05) -> None:
        self.robot = robot
        #: Start postures: the arm's current one first (``start``, e.g. after a reset), then fixed ones.
        self.seeds = ((tuple(start),) if start is not None else ()) + _SEEDS
        self.model = robot.model
        self.data = mujoco.MjData(self.model)
        self.iterations, self.damping = iterations, damping
        joints = self.model.dof_jntid[robot.arm_dofs]
        self._limited = self.model.jnt_limited[joints].astype(bool)
        self._range = self.model.jnt_range[joints]
        self._jacp, self._jacr = np.zeros((3, self.model.nv)), np.zeros((3, self.model.nv))

    def error(self, target: Iterable[float], start: Any = None) -> float:
        """Smallest residual (m) of the pinch site to ``target`` with the hand pointing down (``start``: a
        posture to try first, e.g. the arm's current one)."""
        goal = np.asarray(list(target), dtype=float)
        best = np.inf
        for seed in ((tuple(start),) if start is not None else ()) + self.seeds:
            best = min(best, self._solve(goal, seed))
            if best < TOLERANCE / 10:
                break
        return best

    def _solve(self, goal: np.ndarray, seed: Any) -> float:
        robot, model, data = self.robot, self.model, self.data
        data.qpos[:] = model.qpos0
        if seed is not None:
            data.qpos[robot.arm_qpos] = seed
        best = np.inf
        for _ in range(self.iterations):
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            pos = data.site_xpos[robot.pinch_site]
            z_axis = data.site_xmat[robot.pinch_site].reshape(3, 3)[:, 2]
            err_p = goal - pos
            err_r = np.cross(z_axis, np.array([0.0, 0.0, -1.0]))
            best = min(best, float(np.linalg.norm(err_p)) + 0.05 * float(np.linalg.norm(err_r)))
            if best < 1e-4:
                break
            mujoco.mj_jacSite(model, data, self._jacp, self._jacr, robot.pinch_site)
            jac = np.vstack([self._jacp[:, robot.arm_dofs], 0.3 * self._jacr[:, robot.arm_dofs]])
            err = np.concatenate([err_p, 0.3 * err_r])
            dq = jac.T @ np.linalg.solve(jac @ jac.T + self.damping**2 * np.eye(6), err)
            q = data.qpos[robot.arm_qpos] + np.clip(dq, -0.3, 0.3)
            q[self._limited] = np.clip(q[self._limited], self._range[self._limited, 0], self._range[self._limited, 1])
            data.qpos[robot.arm_qpos] = q
        return best


def reach_error(robot: Any, target: Iterable[float]) -> float:
    """One-off :meth:`ReachSolver.error`."""
    return ReachSolver(robot).error(target)
