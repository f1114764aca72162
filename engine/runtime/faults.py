"""Fault injection, configured in YAML (``faults: [...]``), for testing guards and recovery.

Faults are wrappers around the actor and the env (Gymnasium-wrapper style, each with a public ``.inner``),
assembled by the runner; the loop has no fault branches. Chunk faults corrupt what the actor returned
*before* ``R_act`` sees it (every one must be rejected); ``stale_observation`` hands a skill an old sensor
reading (its stamp gives it away); physical faults (``drop_held``, ``push``) perturb the world after a chunk,
for verify/recover to notice and repair; ``diverge`` breaks the simulator, which must end as an
infrastructure failure, not a crash.
"""

from __future__ import annotations

import random
from collections.abc import Callable
from enum import Enum
from typing import Any

from pydantic import Field, PositiveInt

from engine.lazy import np
from engine.runtime.components import Actor, EnvAdapter
from engine.runtime.wrappers import Wrapper
from engine.spec.loop import Strict
from engine.types import ActReply, ActRequest, Observation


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


CHUNK_FAULTS = frozenset(
    {
        FaultKind.nan_chunk,
        FaultKind.inf_chunk,
        FaultKind.wrong_shape_chunk,
        FaultKind.long_chunk,
        FaultKind.empty_chunk,
        FaultKind.out_of_bounds_chunk,
    }
)
PHYSICAL_FAULTS = frozenset({FaultKind.drop_held, FaultKind.push, FaultKind.diverge})


class FaultSpec(Strict):
    """When and how often a fault fires. With no trigger it fires at the first opportunity."""

    kind: FaultKind
    at_chunk: PositiveInt | None = Field(None, description="the N-th chunk of the episode")
    on_verb: str | None = Field(None, description="only while the active subgoal has this verb")
    chunk_on_subgoal: PositiveInt = Field(1, description="with on_verb: the k-th chunk on that subgoal")
    probability: float = Field(1.0, ge=0, le=1)
    times: PositiveInt = 1
    params: dict[str, Any] = Field(default_factory=dict)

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
    """Decides when configured faults fire; ``on_fire(kind, detail)`` is told each time one does."""

    def __init__(self, specs: list[FaultSpec], seed: int = 0, on_fire: Callable[[str, str], None] | None = None) -> None:
        self.specs = list(specs)
        self.on_fire = on_fire
        self.reset(seed)

    def reset(self, seed: int) -> None:
        """New episode: counters back to zero, reseeded."""
        self.rng = random.Random(seed + 7919)
        self.fired = [0] * len(self.specs)
        self.attempts = 0
        self.executed = 0

    def _fire(self, kind: FaultKind, detail: str) -> None:
        if self.on_fire is not None:
            self.on_fire(kind.value, detail)

    def _due(self, i: int, spec: FaultSpec, count: int, verb: str | None, on_subgoal: int) -> bool:
        if self.fired[i] >= spec.times or (spec.at_chunk is not None and count != spec.at_chunk):
            return False
        if spec.on_verb is not None and (verb != spec.on_verb or on_subgoal != spec.chunk_on_subgoal):
            return False
        if self.rng.random() >= spec.probability:
            return False
        self.fired[i] += 1
        return True

    def corrupt(self, actions: Any, verb: str | None, on_subgoal: int) -> Any:
        """Before ``R_act``: maybe corrupt the actor's chunk."""
        self.attempts += 1
        for i, spec in enumerate(self.specs):
            if spec.kind in CHUNK_FAULTS and self._due(i, spec, self.attempts, verb, on_subgoal):
                self._fire(spec.kind, f"chunk {self.attempts}")
                return _CORRUPT[spec.kind](np.asarray(actions), spec.params)
        return actions

    def after_chunk(self, env: Any, verb: str | None, on_subgoal: int) -> None:
        """After a chunk ran: maybe perturb the world."""
        self.executed += 1
        for i, spec in enumerate(self.specs):
            if spec.physical and self._due(i, spec, self.executed, verb, on_subgoal):
                detail = env.perturb(spec.kind.value, **spec.params)
                self._fire(spec.kind, str(detail))
                return

    def stale(self, obs: Observation, previous: Observation | None) -> Observation:
        """When a skill captures: maybe hand back the previous (older) reading instead."""
        for i, spec in enumerate(self.specs):
            older = previous is not None and previous.step < obs.step
            if spec.kind is FaultKind.stale_observation and older and self._due(i, spec, self.executed, None, 0):
                self._fire(spec.kind, f"reading from step {previous.step} at step {obs.step}")  # type: ignore[union-attr]
                return previous  # type: ignore[return-value]
        return obs


class FaultyActor(Wrapper):
    """The actor, with chunk faults applied to its replies (and the chunk's end armed for physical faults)."""

    def __init__(self, inner: Any, injector: FaultInjector, env: FaultyEnv | None = None) -> None:
        super().__init__(inner)
        self.injector = injector
        self.env = env

    def reset(self, seed: int) -> None:
        """Reset the injector and the inner actor."""
        self.injector.reset(seed)
        if hasattr(self.inner, "reset"):
            self.inner.reset(seed)

    def act(self, request: ActRequest) -> Any:
        """The inner actor's reply, maybe corrupted."""
        reply = self.inner.act(request)
        verb = request.subgoal.verb if request.subgoal is not None else None
        on_subgoal = request.chunks_on_subgoal + 1
        if isinstance(reply, ActReply):
            reply = ActReply(self.injector.corrupt(reply.actions, verb, on_subgoal), reply.request_id, reply.info)
        else:
            reply = self.injector.corrupt(reply, verb, on_subgoal)
        if self.env is not None:
            self.env.arm(len(np.asarray(reply.actions if isinstance(reply, ActReply) else reply)), verb, on_subgoal)
        return reply


class FaultyEnv(Wrapper):
    """The env, with stale readings and physical perturbations after a chunk."""

    def __init__(self, inner: Any, injector: FaultInjector) -> None:
        super().__init__(inner)
        self.injector = injector
        self._previous: Observation | None = None
        self._armed: tuple[int, str | None, int] | None = None  # (horizon, verb, chunk on subgoal)
        self._stepped = 0

    def reset(self, seed: int) -> None:
        """New episode."""
        self.inner.reset(seed)
        self._previous, self._armed, self._stepped = None, None, 0

    def arm(self, horizon: int, verb: str | None, on_subgoal: int) -> None:
        """A chunk is about to run: perturb once it has (a chunk R_act rejects never steps, and disarms)."""
        self._armed, self._stepped = (horizon, verb, on_subgoal), 0

    def _chunk_over(self) -> None:
        armed, self._armed = self._armed, None
        if armed is not None and self._stepped:
            self.injector.after_chunk(self.inner, armed[1], armed[2])

    def step(self, action: Any) -> None:
        """Step the inner env; after a chunk's last action, maybe perturb."""
        self.inner.step(action)
        self._stepped += 1
        if self._armed is not None and self._stepped >= self._armed[0]:
            self._chunk_over()

    def observe(self) -> Observation:
        """The inner reading, or maybe the previous one (a truncated chunk's perturbation comes first)."""
        if self._armed is not None:
            self._chunk_over()
        obs = self.inner.observe()
        previous, self._previous = self._previous, obs
        return self.injector.stale(obs, previous)


def with_faults(actor: Actor | None, env: EnvAdapter, specs: list[FaultSpec], seed: int) -> tuple[Any, Any, FaultInjector]:
    """Wrap ``actor`` and ``env`` with the configured faults; returns (actor, env, injector)."""
    injector = FaultInjector(specs, seed)
    faulty_env = FaultyEnv(env, injector)
    return (FaultyActor(actor, injector, faulty_env) if actor is not None else None), faulty_env, injector
