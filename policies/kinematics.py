"""Open-loop arm planning on a scratch ``MjData``: resolved-rate (damped least squares) control of the
pinch site, position first and orientation in what is left, integrated kinematically over a chunk, with
velocity-servo gravity feed-forward.

The real environment is never stepped here: the planner copies the arm configuration into its own
``MjData`` and integrates ``q += dq * dt`` with ``mj_kinematics``/``mj_jacSite``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

#: Fraction of each joint's velocity bound the planner may use (leaves room for feed-forward terms).
_SPEED_FRACTION = 0.95
#: Joint accelerations (rad/s^2) the velocity servos reach under their torque limits (large, small joints).
_ACCEL = np.array([6.0, 6.0, 6.0, 3.5, 3.5, 3.5])
#: Effective finger joint speed (rad/s) under the hand's force-limited servo, and the gain toward a closure.
FINGER_SPEED, FINGER_GAIN = 1.4, 4.0
#: Below this singular value (of the orientation task inside the position task's null space) the
#: orientation is damped, up to ``_WRIST_DAMPING``: near the wrist singularity the hand gives up a little
#: orientation instead of spinning the wrist or stalling.
_WRIST_EPS, _WRIST_DAMPING = 0.12, 0.12


@dataclass(frozen=True)
class Waypoint:
    """A pinch-site goal: position, rotation matrix (columns = site axes; ``None`` leaves the hand's
    orientation free, which lets the arm move faster), and reach tolerance (m)."""

    pos: np.ndarray
    rot: np.ndarray | None
    tol: float = 0.01
    #: Pinch-site speed cap (m/s) toward this waypoint; ``None`` uses the plan's speed.
    speed: float | None = None
    #: Stay on this waypoint at least until this step of the chunk (let the fingers open first).
    dwell: int = 0


def down_rotation(yaw: float) -> np.ndarray:
    """Pinch-site rotation with z pointing down and the closing (x) axis at ``yaw``."""
    x = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    z = np.array([0.0, 0.0, -1.0])
    return np.stack([x, np.cross(z, x), z], axis=1)


class ArmPlanner:
    """Plans ``(H, 6)`` arm velocity commands that drive the pinch site through waypoints."""

    def __init__(self, robot, *, lin_speed: float = 0.3, ang_speed: float = 1.6, gain: float = 8.0, damping: float = 0.04) -> None:
        self.robot = robot
        self.data = mujoco.MjData(robot.model)
        self.lin_speed, self.ang_speed, self.gain, self.damping = lin_speed, ang_speed, gain, damping
        nv = robot.model.nv
        self._jacp, self._jacr, self._bias = np.zeros((3, nv)), np.zeros((3, nv)), np.zeros(nv)
        self._quat, self._err = np.zeros(4), np.zeros(3)
        #: Step of the last plan at which the pinch site reached the final waypoint (``None``: it did not).
        self.arrival: int | None = None
        #: Per waypoint of the last plan, the step at which the plan moved on from it (or arrived, for the
        #: last one); ``None`` where it never did.
        self.passed: list[int | None] = []

    def plan(
        self,
        arm_qpos: np.ndarray,
        finger_qpos: np.ndarray,
        waypoints: Sequence[Waypoint],
        horizon: int,
        *,
        lin_speed: float | None = None,
        arm_qvel: np.ndarray | None = None,
    ) -> np.ndarray:
        """Velocity commands for ``horizon`` control steps; holds still once the last waypoint is reached.

        Joint rates start from ``arm_qvel`` and change no faster than the servos can accelerate, so the
        real arm follows the plan closely.
        """
        robot, data = self.robot, self.data
        data.qpos[:] = robot.model.qpos0
        data.qpos[robot.arm_qpos] = arm_qpos
        data.qpos[robot.finger_qpos] = finger_qpos
        speed = self.lin_speed if lin_speed is None else lin_speed
        out = np.zeros((horizon, len(robot.arm_dofs)))
        rate = np.zeros(len(robot.arm_dofs)) if arm_qvel is None else np.array(arm_qvel, dtype=float)
        step = _ACCEL * robot.control_dt
        index, self.arrival = 0, None
        self.passed = [None] * len(waypoints)
        for k in range(horizon):
            mujoco.mj_kinematics(robot.model, data)
            mujoco.mj_comPos(robot.model, data)
            pos = data.site_xpos[robot.pinch_site]
            while (
                index < len(waypoints) - 1
                and k >= waypoints[index].dwell
                and np.linalg.norm(waypoints[index].pos - pos) < waypoints[index].tol
            ):
                self.passed[index] = k
                index += 1
            goal = waypoints[index]
            if self.arrival is None and index == len(waypoints) - 1 and self._arrived(goal, pos):
                self.arrival = self.passed[index] = k
            dq = self._rate(goal, speed if goal.speed is None else goal.speed)
            change = dq - rate
            # Scale the whole change when a joint would exceed its acceleration: the hand keeps its heading.
            rate = rate + change / max(1.0, float(np.max(np.abs(change) / step)))
            out[k] = self._command(rate)
            data.qpos[robot.arm_qpos] += rate * robot.control_dt
        return out

    def _arrived(self, goal: Waypoint, pos: np.ndarray) -> bool:
        if goal.rot is None:
            return bool(np.linalg.norm(goal.pos - pos) <= max(goal.tol, 0.003))
        rot = self.data.site_xmat[self.robot.pinch_site].reshape(3, 3)
        cos = (np.trace(goal.rot.T @ rot) - 1.0) / 2.0
        return bool(np.linalg.norm(goal.pos - pos) <= max(goal.tol, 0.003) and cos >= np.cos(0.08))

    def _rate(self, goal: Waypoint, speed: float) -> np.ndarray:
        robot, data = self.robot, self.data
        site = robot.pinch_site
        v = _cap(self.gain * (goal.pos - data.site_xpos[site]), speed)
        mujoco.mj_jacSite(robot.model, data, self._jacp, self._jacr, site)
        if goal.rot is None:
            jacp = self._jacp[:, robot.arm_dofs]
            dq = jacp.T @ np.linalg.solve(jacp @ jacp.T + self.damping**2 * np.eye(3), v)
        else:
            mujoco.mju_mat2Quat(self._quat, (goal.rot @ data.site_xmat[site].reshape(3, 3).T).ravel())
            mujoco.mju_quat2Vel(self._err, self._quat, 1.0)
            w = _cap(self.gain * self._err, self.ang_speed)
            dq = _prioritised(self._jacp[:, robot.arm_dofs], self._jacr[:, robot.arm_dofs], v, w, self.damping)
        scale = np.max(np.abs(dq) / (robot.arm_vmax * _SPEED_FRACTION))
        return dq / scale if scale > 1.0 else dq

    def _command(self, dq: np.ndarray) -> np.ndarray:
        """Velocity target that makes the servo track ``dq`` despite gravity and joint damping."""
        robot, data = self.robot, self.data
        data.qvel[:] = 0.0
        mujoco.mj_rne(robot.model, data, 0, self._bias)
        bias = self._bias[robot.arm_dofs]
        command = dq * (1.0 + robot.arm_damping / robot.arm_kv) + bias / robot.arm_kv
        return np.clip(command, -robot.arm_vmax, robot.arm_vmax)


def _prioritised(jacp: np.ndarray, jacr: np.ndarray, v: np.ndarray, w: np.ndarray, damping: float) -> np.ndarray:
    """Joint rates for the pinch twist ``(v, w)``: position first, orientation with what is left.

    Both stages are damped least squares, the second with damping that grows as the orientation task loses
    rank inside the position task's null space (the wrist singularity): there the hand gives up a little
    orientation instead of spinning the wrist joints or stalling.
    """
    eye = np.eye(jacp.shape[1])
    pinv_p = jacp.T @ np.linalg.inv(jacp @ jacp.T + damping**2 * np.eye(3))
    dq1 = pinv_p @ v
    null = eye - pinv_p @ jacp
    jr = jacr @ null
    u, sv, vt = np.linalg.svd(jr, full_matrices=False)
    lam2 = damping**2 + np.where(sv < _WRIST_EPS, (1.0 - (sv / _WRIST_EPS) ** 2) * _WRIST_DAMPING**2, 0.0)
    dq2 = vt.T @ ((sv / (sv**2 + lam2)) * (u.T @ (w - jacr @ dq1)))
    return dq1 + null @ dq2


def _cap(vector: np.ndarray, limit: float) -> np.ndarray:
    norm = float(np.linalg.norm(vector))
    return vector * (limit / norm) if norm > limit else vector


def finger_rates(finger_qpos: np.ndarray, goal: np.ndarray, horizon: int, dt: float = 0.04) -> np.ndarray:
    """(horizon, 3) finger velocity commands toward the joint angles ``goal``, integrated with the fingers' effective speed."""
    q = np.array(finger_qpos, dtype=float)
    goal = np.asarray(goal, dtype=float)
    out = np.zeros((horizon, len(q)))
    for k in range(horizon):
        out[k] = np.clip(FINGER_GAIN * (goal - q), -FINGER_SPEED, FINGER_SPEED)
        q = q + out[k] * dt
    return out
