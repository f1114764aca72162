"""What a running skill sees: its declared reads, its declared writes, the components, and ``act``.

A skill never touches the environment's ``step``: physical action goes through :meth:`SkillContext.act`,
which stores the chunk as an artifact, checks ``R_act`` and only then steps the simulator. Reading or
writing an artifact kind the contract does not declare raises :class:`ContractViolation`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from engine.runtime.artifacts import Artifact
from engine.compile.compiled import CompiledSkill
from engine.runtime.components import ActionSpec, Observation
from engine.errors import EskError
from engine.runtime.state import EpisodeState, Failure

if TYPE_CHECKING:
    from engine.runtime.loop import AgentLoop


class ContractViolation(EskError):
    """A skill read or wrote outside its contract, or skipped a postcondition."""


@dataclass(frozen=True)
class SkillResult:
    """What a skill may return: a route to request (declared in its contract) and free-form info."""

    route: str | None = None
    info: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class ExecutionReport:
    """``e_t``: what happened when a chunk ran."""

    horizon: int
    executed: int
    env_steps: int
    truncated: bool
    seconds: float

    def summary(self) -> dict[str, Any]:
        """Compact form."""
        return {"H": self.horizon, "executed": self.executed, "env_steps": self.env_steps, "truncated": self.truncated}


class EnvView:
    """The environment as skills see it: sensors and privileged state, but no ``step``, ``reset`` or evaluator."""

    def __init__(self, loop: AgentLoop) -> None:
        self._loop = loop
        env = loop.env
        self.task_name: str = env.task_name
        self.instruction: str = env.instruction
        self.plan_template: tuple[str, ...] = tuple(env.plan_template)
        self.action_spec: ActionSpec = env.action_spec
        self.max_steps: int = env.max_steps

    @property
    def steps(self) -> int:
        """Control steps since reset."""
        return self._loop.env.steps

    def capture(self) -> Observation:
        """Read the sensors, stamped with the env step (fault injection may hand back an older reading)."""
        loop = self._loop
        t0 = time.perf_counter()
        obs = Observation(loop.env.steps, loop.env.observe())
        loop.timers["env"] += time.perf_counter() - t0
        if loop.faults is None:
            return obs
        return loop.fault(loop.faults.observation(obs, loop.env.steps))

    def world(self) -> Any:
        """Privileged simulator state, for oracle components."""
        t0 = time.perf_counter()
        try:
            return self._loop.env.world()
        finally:
            self._loop.timers["env"] += time.perf_counter() - t0

    def entities(self) -> Mapping[str, str]:
        """Named things in the scene."""
        return self._loop.env.entities()


class SkillContext:
    """Passed to every skill call: ``fn(ctx, **payload)``."""

    def __init__(self, loop: AgentLoop, state: EpisodeState, skill: CompiledSkill, payload: Mapping[str, Any]) -> None:
        self._loop = loop
        self._state = state
        self.skill = skill
        self.payload = dict(payload)
        self.params: Mapping[str, Any] = skill.spec.params
        self.written: list[str] = []
        self.env = loop.env_view
        self.actor = loop.actor
        self.verifier = loop.verifier
        self.planner = loop.planner

    # ---------------------------------------------------------- state

    @property
    def phase(self) -> str:
        """Current phase."""
        return self._state.phase

    @property
    def step(self) -> int:
        """Current loop step."""
        return self._state.step

    @property
    def instruction(self) -> str:
        """The task instruction ``x``."""
        return self._state.instruction

    @property
    def chunks_on_subgoal(self) -> int:
        """Chunks executed on the active subgoal so far."""
        return self._state.chunks_on_subgoal

    @property
    def last_failure(self) -> Failure | None:
        """The latest failure evidence."""
        return self._state.last_failure

    def budget(self, name: str) -> tuple[int, int]:
        """(used, limit) of a declared budget."""
        return self._state.budget_used(name), self._state.compiled.budgets[name]

    # ---------------------------------------------------------- artifacts

    def _readable(self, kind: str) -> None:
        if kind not in self.skill.spec.writes and kind not in self.skill.optional and all(kind != k for k, _ in self.skill.reads):
            raise ContractViolation(f"skill '{self.skill.name}' reads '{kind}', which its contract does not declare (reads/optional)")

    def read(self, kind: str, default: Any = None) -> Any:
        """The current value of a declared input (``default`` if an optional input is absent)."""
        self._readable(kind)
        return self._state.store.value(kind, default)

    def artifact(self, kind: str) -> Artifact | None:
        """The current artifact of a declared input, with provenance."""
        self._readable(kind)
        return self._state.store.get(kind)

    def is_fresh(self, kind: str) -> bool:
        """Freshness of a declared input."""
        self._readable(kind)
        return self._state.store.is_fresh(kind)

    def write(self, kind: str, value: Any) -> Artifact:
        """Store a new version of a declared output (dependents go stale automatically)."""
        if kind not in self.skill.writes:
            raise ContractViolation(f"skill '{self.skill.name}' wrote '{kind}', which its contract does not declare (writes: {sorted(self.skill.writes)})")
        self.written.append(kind)
        return self._loop.write(self._state, kind, value, producer=self.skill.name)

    def note_failure(self, code: str, message: str = "", **evidence: Any) -> None:
        """Record failure evidence without failing the skill (e.g. a verdict that the subgoal went wrong)."""
        state = self._state
        self._loop.record_failure(state, Failure(state.step, self.skill.name, state.phase, code, False, None, message, evidence))

    # ---------------------------------------------------------- action

    def act(self, actions: np.ndarray, action_type: str | None = None) -> ExecutionReport:
        """Store ``actions`` as the chunk artifact, check ``R_act``, then execute it (physical skills only)."""
        if not self.skill.physical:
            raise ContractViolation(f"skill '{self.skill.name}' has no chunk contract (chunk: {{max_horizon: …}}) and may not act")
        return self._loop.act(self._state, self, actions, action_type)


class EffectContext:
    """Passed to a route effect: the route, the store (declared effect writes only), the plan state."""

    def __init__(self, loop: AgentLoop, state: EpisodeState, route: str, writes: frozenset[str]) -> None:
        self._loop = loop
        self._state = state
        self.route = route
        self._writes = writes  # kinds the effect may write or discard

    @property
    def step(self) -> int:
        """Current loop step."""
        return self._state.step

    @property
    def last_failure(self) -> Failure | None:
        """The latest failure evidence."""
        return self._state.last_failure

    def read(self, kind: str, default: Any = None) -> Any:
        """Current value of any artifact kind."""
        return self._state.store.value(kind, default)

    def write(self, kind: str, value: Any) -> Artifact:
        """Store a new version of a kind the effect declares it writes."""
        if kind not in self._writes:
            raise ContractViolation(f"route effect of '{self.route}' wrote '{kind}', which its registration does not declare")
        return self._loop.write(self._state, kind, value, producer=f"route:{self.route}")

    def discard(self, kind: str) -> None:
        """Remove the current artifact of a declared kind; its dependents go stale."""
        if kind not in self._writes:
            raise ContractViolation(f"route effect of '{self.route}' discarded '{kind}', which its registration does not declare")
        self._loop.discard(self._state, kind, producer=f"route:{self.route}")
