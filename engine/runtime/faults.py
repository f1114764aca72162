"""Fault injection, configured in YAML (``faults: [...]``), for testing guards and recovery.

Chunk faults corrupt what the actor returned *before* ``R_act`` sees it (every one must be rejected);
``stale_observation`` hands a skill an old sensor reading (its stamp gives it away); physical faults
(``drop_held``, ``push``) perturb the world after a chunk, for verify/recover to notice and repair;
``diverge`` breaks the simulator, which must end as an infrastructure failure, not a crash.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from enum import Enum
from typing import Any

import numpy as np
from pydantic import Field, PositiveInt

from engine.runtime.components import Observation
from engine.spec.loop import Strict
from engine.runtime.state import SUBGOAL, EpisodeState


class FaultKind(str, Enum):
    """What a fault does."""

    nan_chunk = "nan_chunk"
    inf_chunk = "inf_chunk"
    wrong_shape_chunk = "wrong_shape_chunk"
    long_chunk = "long_chunk"
    empty_chunk = "empty_chunk"
    out_of_bounds_chunk = "out_of_bounds_chunk"
    stale_observation = "stale_observation"
    drop_held = "drop_held"
    push = "push"
    diverge = "diverge"


CHUNK_FAULTS = frozenset({FaultKind.nan_chunk, FaultKind.inf_chunk, FaultKind.wrong_shape_chunk, FaultKind.long_chunk, FaultKind.empty_chunk, FaultKind.out_of_bounds_chunk})
PHYSICAL_FAULTS = frozenset({FaultKind.drop_held, FaultKind.push, FaultKind.diverge})


class FaultSpec(Strict):
    """When and how often a fault fires. With no trigger it fires at the first opportunity."""

    kind: FaultKind
    at_chunk: PositiveInt | None = Field(None, description="the N-th chunk of the episode")
    on_verb: str | None = Field(None, description="only while the active subgoal has this verb")
    chunk_on_subgoal: PositiveInt = Field(1, description="with on_verb: the k-th chunk on that subgoal")
    probability: float = Field(1.0, ge=0, le=1)
    times: PositiveInt = 1
    params: dict[str, Any] = {}

    @property
    def physical(self) -> bool:
        """Whether the fault needs the env's ``perturb``."""
        return self.kind in PHYSICAL_FAULTS


_CORRUPT: dict[FaultKind, Callable[[np.ndarray, dict[str, Any]], np.ndarray]] = {
    FaultKind.nan_chunk: lambda a, p: _set(a, (0, 0), np.nan),
    FaultKind.inf_chunk: lambda a, p: _set(a, (-1, -1), np.inf),
    FaultKind.wrong_shape_chunk: lambda a, p: a[:, :-1].copy(),
    FaultKind.long_chunk: lambda a, p: np.resize(a, (int(p.get("horizon", 1000)), *a.shape[1:])),
    FaultKind.empty_chunk: lambda a, p: a[:0].copy(),
    FaultKind.out_of_bounds_chunk: lambda a, p: a * float(p.get("scale", 1e3)) + 1.0,
}


def _set(a: np.ndarray, index: tuple[int, int], value: float) -> np.ndarray:
    out = np.array(a, dtype=float, copy=True)
    out[index] = value
    return out


class FaultInjector:
    """Fires configured faults; each hook returns ``(value, fired)`` with ``fired = (kind, detail) | None``."""

    def __init__(self, specs: list[FaultSpec], seed: int = 0) -> None:
        self.specs = list(specs)
        self.reset(seed)

    def reset(self, seed: int) -> None:
        """New episode: counters back to zero, reseeded."""
        self.rng = random.Random(seed + 7919)
        self.fired = [0] * len(self.specs)
        self.attempts = 0
        self.executed = 0
        self._last_obs: Observation | None = None

    def _due(self, i: int, spec: FaultSpec, count: int, state: EpisodeState | None, on_subgoal: int) -> bool:
        if self.fired[i] >= spec.times or (spec.at_chunk is not None and count != spec.at_chunk):
            return False
        if spec.on_verb is not None:
            active = state.store.value(SUBGOAL) if state is not None else None
            verb = getattr(getattr(active, "subgoal", None), "verb", None)
            if verb != spec.on_verb or on_subgoal != spec.chunk_on_subgoal:
                return False
        if self.rng.random() >= spec.probability:
            return False
        self.fired[i] += 1
        return True

    def corrupt(self, actions: np.ndarray, state: EpisodeState) -> tuple[np.ndarray, tuple[str, str] | None]:
        """Before ``R_act``: maybe corrupt the actor's chunk."""
        self.attempts += 1
        for i, spec in enumerate(self.specs):
            if spec.kind in CHUNK_FAULTS and self._due(i, spec, self.attempts, state, state.chunks_on_subgoal + 1):
                return _CORRUPT[spec.kind](np.asarray(actions), spec.params), (spec.kind.value, f"chunk {self.attempts}")
        return actions, None

    def after_chunk(self, env: Any, state: EpisodeState) -> tuple[None, tuple[str, str] | None]:
        """After a chunk ran: maybe perturb the world."""
        self.executed += 1
        for i, spec in enumerate(self.specs):
            if spec.physical and self._due(i, spec, self.executed, state, state.chunks_on_subgoal + 1):
                detail = env.perturb(spec.kind.value, **spec.params)
                return None, (spec.kind.value, str(detail))
        return None, None

    def observation(self, obs: Observation, env_steps: int) -> tuple[Observation, tuple[str, str] | None]:
        """When a skill captures: maybe hand back the previous (older) reading instead."""
        previous, self._last_obs = self._last_obs, obs
        for i, spec in enumerate(self.specs):
            if spec.kind is FaultKind.stale_observation and previous is not None and previous.step < env_steps:
                if self._due(i, spec, self.executed, None, 0):
                    return previous, (spec.kind.value, f"reading from step {previous.step} at step {env_steps}")
        return obs, None
