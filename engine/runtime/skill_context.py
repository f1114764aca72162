"""What a running skill (or route effect) sees: thin clients of the :class:`~engine.runtime.episode.Episode`.

A :class:`SkillContext` lets a skill read the artifact kinds its contract declares, write those it declares,
use the components, and act. Physical action goes through :meth:`SkillContext.act`, which the episode stores
as the chunk artifact, checks with ``R_act`` against the request it answers, and only then steps the
simulator. An :class:`EffectContext` lets a route effect write or discard the kinds its registration names.
Reading or writing outside the declaration raises :class:`~engine.errors.ContractViolation`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from engine.compile.compiled import CompiledSkill
from engine.errors import ContractViolation
from engine.runtime.artifacts import Artifact
from engine.runtime.components import EnvAdapter
from engine.runtime.episode import Episode
from engine.types import ActionSpec, ActRequest, ExecutionReport, Failure, Observation

__all__ = ["ContractViolation", "EffectContext", "EnvView", "SkillContext", "SkillResult"]


@dataclass(frozen=True)
class SkillResult:
    """What a skill may return: a route to request (declared in its contract) and free-form info."""

    route: str | None = None
    info: Mapping[str, Any] = field(default_factory=dict)


class EnvView:
    """The environment as skills see it: sensors and privileged state, but no ``step``, ``reset`` or evaluator."""

    def __init__(self, env: EnvAdapter) -> None:
        self._env = env
        self.task_name: str = env.task_name
        self.instruction: str = env.instruction
        self.plan_template: tuple[str, ...] = tuple(env.plan_template)
        self.action_spec: ActionSpec = env.action_spec
        self.max_steps: int = env.max_steps

    def refresh(self) -> None:
        """Re-read what a reset may change (instruction, plan template)."""
        self.instruction = self._env.instruction
        self.plan_template = tuple(self._env.plan_template)

    @property
    def steps(self) -> int:
        """Control steps since reset."""
        return self._env.steps

    def capture(self) -> Observation:
        """Read the sensors now, stamped with the env step they were read at."""
        return self._env.observe()

    def world(self) -> Any:
        """Privileged simulator state, for oracle components."""
        return self._env.world()

    def entities(self) -> Mapping[str, str]:
        """Named things in the scene."""
        return self._env.entities()


class _Client:
    """Common part of the two contexts: reads through the episode's store, writes declared kinds only."""

    def __init__(self, episode: Episode, producer: str, writes: frozenset[str]) -> None:
        self._episode = episode
        self._state = episode.state
        self._producer = producer
        self._writes = writes
        self.written: list[str] = []

    @property
    def step(self) -> int:
        """Current loop step."""
        return self._state.step

    @property
    def last_failure(self) -> Failure | None:
        """The latest failure evidence."""
        return self._state.last_failure

    def _check_write(self, kind: str, verb: str) -> None:
        if kind not in self._writes:
            raise ContractViolation(
                f"'{self._producer}' {verb} '{kind}', which its contract does not declare (writes: {sorted(self._writes)})"
            )

    def write(self, kind: str, value: Any) -> Artifact:
        """Store a new version of a declared output (dependents go stale automatically)."""
        self._check_write(kind, "wrote")
        self.written.append(kind)
        return self._episode.write(kind, value, producer=self._producer)


class SkillContext(_Client):
    """Passed to every skill call: ``fn(ctx, **payload)``."""

    def __init__(
        self, episode: Episode, skill: CompiledSkill, payload: Mapping[str, Any], env: EnvView, components: Mapping[str, Any]
    ) -> None:
        super().__init__(episode, skill.name, skill.writes)
        self.skill = skill
        self.payload = dict(payload)
        self.params: Mapping[str, Any] = skill.params
        self.env = env
        self.actor = components.get("actor")
        self.verifier = components.get("verifier")
        self.planner = components.get("planner")
        self._readable_kinds = skill.readable

    @property
    def phase(self) -> str:
        """Current phase."""
        return self._state.phase

    @property
    def instruction(self) -> str:
        """The task instruction ``x``."""
        return self._state.instruction

    @property
    def chunks_on_subgoal(self) -> int:
        """Chunks executed on the active subgoal so far."""
        return self._state.chunks_on_subgoal

    def budget(self, name: str) -> tuple[int, int]:
        """(used, limit) of a declared budget."""
        return self._state.budget_used(name), self._state.budget_limit(name)

    def _readable(self, kind: str) -> None:
        if kind not in self._readable_kinds:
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

    def note_failure(self, code: str, message: str = "", **evidence: Any) -> None:
        """Record failure evidence without failing the skill (e.g. a verdict that the subgoal went wrong)."""
        state = self._state
        self._episode.record_failure(Failure(state.step, self.skill.name, state.phase, code, False, None, message, evidence))

    def request(self, **fields: Any) -> ActRequest:
        """An :class:`ActRequest` with ``fields``, stamped by the runtime with a request id and ``η`` (the
        versions and capture stamps of what the chunk will depend on, as they are now)."""
        self._physical()
        request_id, context = self._episode.request_context(self.skill.chunk_artifact or "action_chunk")
        return ActRequest(**fields, request_id=request_id, context=context)

    def act(self, reply: Any, request: ActRequest, action_type: str | None = None) -> ExecutionReport:
        """Store the actor's reply (an array or an :class:`ActReply`) as the chunk answering ``request``,
        check ``R_act``, then execute it (physical skills only)."""
        self._physical()
        self.written.append(self.skill.chunk_artifact or "action_chunk")  # stored before R_act: rejected chunks are data too
        return self._episode.act(self.skill, reply, request, action_type)

    def _physical(self) -> None:
        if not self.skill.physical:
            raise ContractViolation(f"skill '{self.skill.name}' has no chunk contract (chunk: {{max_horizon: …}}) and may not act")


class EffectContext(_Client):
    """Passed to a route effect: the route, the store (declared effect writes only), the plan state."""

    def __init__(self, episode: Episode, route: str, writes: frozenset[str]) -> None:
        super().__init__(episode, f"route:{route}", writes)
        self.route = route

    def read(self, kind: str, default: Any = None) -> Any:
        """Current value of any artifact kind."""
        return self._state.store.value(kind, default)

    def discard(self, kind: str) -> None:
        """Remove the current artifact of a declared kind; its dependents go stale."""
        self._check_write(kind, "discarded")
        self._episode.discard(kind, producer=self._producer)
