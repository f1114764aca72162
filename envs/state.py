"""The physics state of an episode, compactly: MuJoCo's integration state (time, qpos, qvel, act, warm
start, ctrl, applied forces, mocap, eq_active, userdata) as one float64 vector — what makes the next
``mj_step`` bit-identical — plus the adapter's own counters (control steps, latched predicates).

Saved at every chunk boundary into ``<trace>.states`` (raw float64 rows) with an index ``<trace>.states.index``
(:mod:`envs.states_file`), read back by ``esk replay`` and ``esk run fork=TRACE@STEP``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

SPEC = mujoco.mjtState.mjSTATE_INTEGRATION


def state_size(physics: Any) -> int:
    """Length of the state vector of ``physics``' model."""
    return int(mujoco.mj_stateSize(physics.model.ptr, SPEC))


def get_state(physics: Any) -> np.ndarray:
    """The integration state now, as float64."""
    out = np.empty(state_size(physics))
    mujoco.mj_getState(physics.model.ptr, physics.data.ptr, out, SPEC)
    return out


def set_state(physics: Any, state: np.ndarray) -> None:
    """Restore an integration state and recompute everything derived from it (``mj_forward``)."""
    state = np.asarray(state, dtype=np.float64)
    if state.shape != (state_size(physics),):
        raise ValueError(f"state has {state.size} values; this model's state has {state_size(physics)}")
    mujoco.mj_setState(physics.model.ptr, physics.data.ptr, state, SPEC)
    physics.forward()


@dataclass
class EnvState:
    """What :meth:`envs.dm_env.ManipulationEnv.restore` needs besides the episode's seed."""

    physics: np.ndarray
    steps: int
    latched: list[list[str]] = field(default_factory=list)
