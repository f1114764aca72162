"""Fault injection for recovery tests: drop the held object, push an object, make physics diverge."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict

from engine.lazy import np

KINDS = ("drop_held", "push", "diverge")


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class DropHeldParams(_Params):
    """``drop_held``: open the hand and send ``object`` (default: whatever is held) down."""

    object: str | None = None


class PushParams(_Params):
    """``push``: displace ``object`` by ``delta`` (m) and stop it."""

    object: str
    delta: tuple[float, float, float] = (0.05, 0.0, 0.0)


class DivergeParams(_Params):
    """``diverge``: runaway velocities (``velocity``) or a NaN position (``nan``)."""

    mode: Literal["velocity", "nan"] = "velocity"


#: The params schema of each perturbation (validated at ``esk check``).
PARAMS: dict[str, type[BaseModel]] = {"drop_held": DropHeldParams, "push": PushParams, "diverge": DivergeParams}
#: Downward speed (m/s) given to a dropped object so the closing fingers cannot catch it again.
_DROP_SPEED = 1.0


def perturb(env: Any, kind: str, **params: Any) -> bool:
    """Apply fault ``kind`` to ``env`` (a ManipulationEnv); return whether the world changed.

    ``drop_held`` (``object=`` optional): snap the fingers open and send the held object down.
    ``push`` (``object=``, ``delta=[dx, dy, dz]``): displace an object and stop it.
    ``diverge`` (``mode="velocity"|"nan"``): corrupt the state so the next step raises ``InfraFailure``.
    """
    if kind not in KINDS:
        raise ValueError(f"unknown perturbation {kind!r}; known: {', '.join(KINDS)}")
    physics = env.physics
    if kind == "diverge":
        if params.get("mode", "velocity") == "nan":
            physics.data.qpos[0] = np.nan
        else:
            physics.data.qvel[:] = 1e9
        return True
    if kind == "drop_held":
        name = params.get("object") or env.world().held
        if name is None:
            return False
        _open_fingers(env, physics)
        _set_velocity(env, physics, name, np.array([0.0, 0.0, -_DROP_SPEED]))
        physics.forward()
        return True
    name = params["object"]
    joint = env.binding_object(name).body.freejoint
    if joint is None:
        raise ValueError(f"object {name!r} is fixed and cannot be pushed")
    qpos = physics.bind(joint).qpos
    qpos[:3] = np.array(qpos[:3]) + np.asarray(params.get("delta", (0.05, 0.0, 0.0)), dtype=float)
    physics.bind(joint).qvel[:] = 0.0
    physics.forward()
    return True


def _open_fingers(env: Any, physics: Any) -> None:
    fingers = physics.bind(env._binding.task.hand.joints)
    fingers.qpos[:] = np.array(fingers.range)[:, 0]
    fingers.qvel[:] = 0.0


def _set_velocity(env: Any, physics: Any, name: str, linear: np.ndarray) -> None:
    joint = env.binding_object(name).body.freejoint
    if joint is not None:
        qvel = physics.bind(joint).qvel
        qvel[:3] = linear
        qvel[3:] = 0.0
