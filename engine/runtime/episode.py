"""The running episode's one owner: its state, store writes and what they make stale, failure evidence,
chunk execution (the only call to ``env.step``), and the events that announce all of it.

Skill and effect contexts are thin clients of an :class:`Episode` with declared reads and writes; the loop
only proposes, guards, dispatches and routes. Nothing here knows the loop's vocabulary beyond its roles.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

from engine.compile.compiled import CompiledLoop, CompiledSkill
from engine.errors import ChunkRejected, ContractViolation
from engine.lazy import np
from engine.record.values import summarize
from engine.runtime.artifacts import Artifact, stamp_of
from engine.runtime.components import EnvAdapter
from engine.runtime.decisions import Blocked, RunSkill
from engine.runtime.events import ArtifactDiscarded, ArtifactWritten, ChunkExecuted, DecisionBlocked, Event, FailureRecorded, Invalidated
from engine.runtime.guards import r_act
from engine.runtime.state import EpisodeState
from engine.types import ActionChunk, ActionSpec, ActReply, ActRequest, ExecutionReport, Failure


class Episode:
    """One episode in progress: owns ``s_t`` and every change to it."""

    def __init__(
        self,
        compiled: CompiledLoop,
        env: EnvAdapter,
        action_spec: ActionSpec,
        emit: Callable[[Event], None],
        next_request_id: Callable[[], int],
    ) -> None:
        self.compiled = compiled
        self.env = env
        self.action_spec = action_spec
        self.state = EpisodeState(compiled)
        self.emit = emit
        self._next_request_id = next_request_id
        self._failure_kind = compiled.roles.failure if compiled.roles.failure in compiled.dag.depends_on else None
        self._subgoal_kind = compiled.roles.subgoal

    # ------------------------------------------------------------ the store

    def write(self, kind: str, value: Any, producer: str) -> Artifact:
        """Store a new version of ``kind`` (checked against its declared value type) and announce it,
        with whatever it made stale."""
        expected = self.compiled.value_types.get(kind)
        if expected is not None and not isinstance(value, expected):
            raise ContractViolation(
                f"'{producer}' wrote a {type(value).__name__} as '{kind}', which the loop declares as type '{self.compiled.spec.artifacts[kind].type}'"
            )
        state = self.state
        before = self._fresh_dependents(kind)
        art = state.store.write(kind, value, producer, state.step)
        self.emit(
            ArtifactWritten(
                state.step,
                kind=kind,
                version=art.version,
                producer=producer,
                deps=dict(art.deps),
                world=art.world,
                summary=summarize(value),
                value=value,
            )
        )
        self._announce_stale(kind, before)
        return art

    def discard(self, kind: str, producer: str) -> None:
        """Remove an artifact and announce it (and whatever went stale)."""
        before = self._fresh_dependents(kind)
        self.state.store.discard(kind)
        self.emit(ArtifactDiscarded(self.state.step, kind=kind, producer=producer))
        self._announce_stale(kind, before)

    def _fresh_dependents(self, kind: str) -> list[str]:
        store = self.state.store
        return [k for k in store.dag.dependents.get(kind, ()) if store.is_fresh(k)]

    def _announce_stale(self, kind: str, before: list[str]) -> None:
        """A new version of ``kind`` (or none at all) leaves every dependent inconsistent with it, so what was
        fresh before is exactly what went stale (``tests/engine/test_artifacts.py`` checks this)."""
        if before:
            self.emit(Invalidated(self.state.step, cause=kind, stale=before))

    def _active_subgoal(self) -> str | None:
        """The text of the active subgoal (the ``subgoal`` role), if there is one."""
        active = self.state.store.value(self._subgoal_kind) if self._subgoal_kind else None
        return getattr(getattr(active, "subgoal", None), "text", None)

    # ------------------------------------------------------------ evidence

    def record_failure(self, failure: Failure) -> None:
        """Append failure evidence, store it (the ``failure`` role) and announce it."""
        self.state.failures.append(failure)
        if self._failure_kind is not None:
            self.write(self._failure_kind, failure, producer=failure.source)
        self.emit(
            FailureRecorded(
                failure.step,
                phase=failure.phase,
                source=failure.source,
                code=failure.code,
                infra=failure.infra,
                route=failure.route,
                message=failure.message,
                evidence=failure.evidence,
                subgoal=self._active_subgoal(),
            )
        )

    def block(self, decision: dict[str, Any], blocked: Blocked) -> None:
        """Record a refused decision (or chunk) with the admissible set of this step."""
        state = self.state
        self.emit(
            DecisionBlocked(
                state.step,
                phase=state.phase,
                decision=decision,
                code=blocked.code.value,
                detail=blocked.detail,
                admissible=list(state.admissible),
            )
        )

    # ------------------------------------------------------------ acting

    def request_context(self, chunk_kind: str) -> tuple[int, tuple[tuple[str, int, int | None], ...]]:
        """A new request id and ``η``: the version (and capture stamp, for volatile kinds) of every kind the
        chunk depends on, as the store holds them now — when the request is built."""
        store = self.state.store
        volatile = store.dag.volatile
        context = tuple(
            (k, store.version(k), stamp_of(store.value(k)) if k in volatile else None) for k in store.dag.depends_on[chunk_kind]
        )
        return self._next_request_id(), context

    def act(self, skill: CompiledSkill, reply: Any, request: ActRequest, action_type: str | None = None) -> ExecutionReport:
        """Store the reply as the chunk artifact, check ``R_act`` against the request it answers, execute."""
        if isinstance(reply, ActReply):
            actions, answers = reply.actions, reply.request_id
        else:
            actions, answers = reply, request.request_id
        try:
            actions = np.asarray(actions)
        except (TypeError, ValueError):  # ragged or garbage: R_act rejects the schema
            actions = np.asarray([], dtype=object)
        kind = skill.chunk_artifact or "action_chunk"
        chunk = ActionChunk(actions, action_type or self.action_spec.action_type, request.context, request.request_id, answers)
        self.write(kind, chunk, producer=skill.name)
        blocked = r_act(chunk, self.action_spec, skill.max_horizon or 0, self.state, kind, self.env.steps)
        if blocked is not None:
            self.block(RunSkill(skill.name).to_dict(), blocked)
            raise ChunkRejected(blocked.code.value, blocked.detail)
        return self._execute(skill, chunk)

    def _execute(self, skill: CompiledSkill, chunk: ActionChunk) -> ExecutionReport:
        env, executed, truncated = self.env, 0, False
        state, limit = self.state, self.env.max_steps
        t0 = time.perf_counter()
        try:
            for action in chunk.actions:
                if env.steps >= limit:
                    truncated = True
                    break
                env.step(action)
                executed += 1
        finally:
            dt = time.perf_counter() - t0
            if executed:
                state.store.world_changed(env.steps)
                state.count_chunk()
                self.emit(
                    ChunkExecuted(
                        state.step,
                        skill=skill.name,
                        horizon=chunk.horizon,
                        executed=executed,
                        env_steps=env.steps,
                        subgoal=self._active_subgoal(),
                        seconds=dt,
                    )
                )
        return ExecutionReport(chunk.horizon, executed, env.steps, truncated, dt)
