"""The AgentLoop (paper Algorithm 1): propose, guard, execute or block, record — under a step budget.

Per step: build the admissible set ``A_t``, ask the scheduler for ``d_t``, check its guard, then run the
skill (recording its result, invalidating dependents, applying the route it requests), advance, finish,
or record a blocked decision. Skill failures become explicit evidence through the contract's failure
mapping; infrastructure failures are kept apart. Every step is an event for the observers.
"""

from __future__ import annotations

import logging
import time
import traceback
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from engine.compile.compiled import CompiledLoop, CompiledSkill
from engine.runtime.components import EnvAdapter
from engine.runtime.context import ContextBuilder, to_prompt
from engine.runtime.decisions import AdvanceStage, Blocked, Decision, FinishRun, RunSkill
from engine.errors import ChunkRejected, EskError, InfraFailure, SkillFailure
from engine.runtime.events import (
    ArtifactDiscarded,
    ArtifactWritten,
    ChunkExecuted,
    DecisionBlocked,
    DecisionMade,
    EpisodeEnd,
    EpisodeStart,
    Event,
    FailureRecorded,
    FaultInjected,
    Invalidated,
    PhaseChanged,
    SkillRan,
)
from engine.runtime.guards import ActionChunk, admissible, g_advance, g_finish, guard, r_act
from engine.compile.machine import PhaseMachine
from engine.runtime.skill_context import ContractViolation, EffectContext, EnvView, ExecutionReport, SkillContext
from engine.spec.loop import FINISH, TERMINALS
from engine.runtime.state import CHUNKS_PER_SUBGOAL, FAILURE, PLAN, SUBGOAL, EpisodeState, Failure
from engine.record.stats import EpisodeStats
from engine.record.values import summarize

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


class DecisionView:
    """What a scheduler is given at step t: phase, admissible set, and Ψ on demand."""

    def __init__(self, loop: AgentLoop, state: EpisodeState, options: tuple[Decision, ...]) -> None:
        self.step = state.step
        self.phase = state.phase
        self.admissible = options
        self.compiled = loop.compiled
        self.store = state.store
        self.instruction = state.instruction
        self._loop = loop

    def context(self) -> dict[str, Any]:
        """The compact context Ψ at this step."""
        return self._loop.context.build(self.step, [d.label() for d in self.admissible])

    def prompt(self) -> str:
        """Ψ as prompt text."""
        return to_prompt(self.context())


@dataclass
class EpisodeResult:
    """One episode's outcome and counters (a row of ``summary.json``)."""

    episode: int
    seed: int
    success: bool
    reason: str
    env_steps: int
    wall_s: float
    stats: dict[str, Any]
    timers: dict[str, float]
    subgoals_done: int = 0
    subgoals_total: int = 0
    trace: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def to_summary(self) -> dict[str, Any]:
        """The summary.json form (fields are only ever added, never renamed)."""
        s = self.stats
        return {
            "episode": self.episode,
            "seed": self.seed,
            "success": self.success,
            "reason": self.reason,
            "env_steps": self.env_steps,
            "decisions": s["decisions"],
            "blocked": s["blocked"],
            "chunks": s["chunks"],
            "recoveries": s["recoveries"],
            "infra_failures": s["infra_failures"],
            "agent_failures": s["agent_failures"],
            "subgoals_done": self.subgoals_done,
            "subgoals_total": self.subgoals_total,
            "wall_s": round(self.wall_s, 4),
            "time_s": {k: round(v, 4) for k, v in sorted(self.timers.items())},
            "blocked_by_code": s["blocked_by_code"],
            "failures_by_code": s["failures_by_code"],
            "infra_by_code": s["infra_by_code"],
            "routes": s["routes"],
            "verdicts": s["verdicts"],
            "transitions": s["transitions"],
            "faults": s["faults"],
            "trace": self.trace,
            **self.extra,
        }


class _Timed:
    """Proxy adding the wall time of every method call of ``target`` to ``timers[key]``."""

    def __init__(self, target: Any, timers: Counter[str], key: str) -> None:
        self._target, self._timers, self._key = target, timers, key

    def __getattr__(self, name: str) -> Any:
        attr = getattr(self._target, name)
        if not callable(attr):
            return attr

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return attr(*args, **kwargs)
            finally:
                self._timers[self._key] += time.perf_counter() - t0

        return timed


class AgentLoop:
    """Runs episodes of a compiled loop against an environment with a scheduler and components."""

    def __init__(
        self,
        compiled: CompiledLoop,
        env: EnvAdapter,
        scheduler: Any,
        *,
        actor: Any = None,
        verifier: Any = None,
        planner: Any = None,
        faults: Any = None,
        observers: Sequence[Any] = (),
    ) -> None:
        self.compiled = compiled
        self.env = env
        self.scheduler = scheduler
        self.timers: Counter[str] = Counter()
        self.actor = _Timed(actor, self.timers, "actor") if actor is not None else None
        self.verifier = _Timed(verifier, self.timers, "verifier") if verifier is not None else None
        self.planner = _Timed(planner, self.timers, "planner") if planner is not None else None
        self.action_spec = getattr(actor, "action_spec", None) or env.action_spec
        self.faults = faults
        self.context = ContextBuilder(compiled)
        self.base_observers = list(observers)
        self.machine = PhaseMachine(compiled, {"advance": self._advance_ok, "finish": self._finish_ok})
        self.env_view = EnvView(self)
        self._observers: list[Any] = []
        self._state: EpisodeState | None = None

    # ------------------------------------------------------------ episode

    def run_episode(self, seed: int, *, episode: int = 0, observers: Iterable[Any] = ()) -> EpisodeResult:
        """Run one episode from ``seed`` to finish, abort, time-out or step budget."""
        stats = EpisodeStats()
        self._observers = [self.context, stats, *self.base_observers, *observers]
        self.timers.clear()
        t_start = time.perf_counter()
        state = self._state = EpisodeState(self.compiled)
        self.machine.reset()
        reset_failure = self._reset(seed, state)
        self._emit(EpisodeStart(0, task=self.env.task_name, seed=seed, instruction=self.env.instruction, loop=self.compiled.spec.name, episode=episode))
        if reset_failure is not None:
            self.record_failure(state, reset_failure)
            state.done = "infra"
        while state.done is None:
            if state.step >= self.compiled.budgets["steps"]:
                state.done = "budget:steps"
            elif self.env.steps >= self.env.max_steps:
                state.done = "time"
            else:
                self._decide(state)
                state.step += 1
        success = self._evaluate(state)
        return self._finish_episode(state, stats, seed, episode, success, time.perf_counter() - t_start)

    def _reset(self, seed: int, state: EpisodeState) -> Failure | None:
        t0 = time.perf_counter()
        try:
            self.env.reset(seed)
        except InfraFailure as e:
            return Failure(0, "env", state.phase, e.code, True, None, str(e), dict(e.evidence))
        finally:
            self.timers["env"] += time.perf_counter() - t0
        state.instruction = self.env.instruction
        for component in (self.scheduler, self.faults, getattr(self.actor, "_target", None), getattr(self.verifier, "_target", None)):
            if component is not None and hasattr(component, "reset"):
                component.reset(seed)
        return None

    def _evaluate(self, state: EpisodeState) -> bool:
        t0 = time.perf_counter()
        try:
            return bool(self.env.evaluate())
        except InfraFailure as e:
            self.record_failure(state, Failure(state.step, "env", state.phase, e.code, True, None, str(e), dict(e.evidence)))
            return False
        finally:
            self.timers["env"] += time.perf_counter() - t0

    def _finish_episode(self, state: EpisodeState, stats: EpisodeStats, seed: int, episode: int, success: bool, wall: float) -> EpisodeResult:
        plan = state.store.value(PLAN)
        done = sum(s == "done" for s in plan.status) if plan is not None and hasattr(plan, "status") else 0
        total = len(plan.status) if plan is not None and hasattr(plan, "status") else 0
        timers = dict(self.timers)
        timers["engine"] = max(0.0, wall - sum(v for k, v in timers.items() if k != "skills"))
        result = EpisodeResult(episode, seed, success, state.done or "", self.env.steps, wall, stats.to_dict(), timers, done, total, extra={"finish_reason": state.finish_reason})
        self._emit(EpisodeEnd(state.step, reason=result.reason, success=success, env_steps=self.env.steps, stats=result.to_summary()))
        return result

    # ------------------------------------------------------------ one decision

    def _decide(self, state: EpisodeState) -> None:
        options = admissible(self.compiled, state)
        t0 = time.perf_counter()
        try:
            d = self.scheduler.propose(DecisionView(self, state, options))
        except Exception as e:  # noqa: BLE001 - a scheduler that cannot answer (a server down) ends the episode as infra
            self.record_failure(state, Failure(state.step, "scheduler", state.phase, getattr(e, "code", "scheduler_failed"), True, None, f"{type(e).__name__}: {e}"))
            state.done = "infra"
            return
        finally:
            self.timers["scheduler"] += time.perf_counter() - t0
        dt = time.perf_counter() - t0
        d_json = d.to_dict() if isinstance(d, RunSkill | AdvanceStage | FinishRun) else {"kind": "invalid", "repr": repr(d)[:200]}
        labels = [o.label() for o in options]
        self._emit(DecisionMade(state.step, phase=state.phase, decision=d_json, admissible=labels, seconds=dt))
        payload, blocked = guard(self.compiled, state, d)
        if blocked is not None:
            self._block(state, d_json, blocked, labels)
        elif isinstance(d, RunSkill):
            self._run_skill(state, self.compiled.skills[d.skill], payload or {})
        elif isinstance(d, AdvanceStage):
            self._transition(state, "advance")
        else:
            state.finish_reason = d.reason  # type: ignore[union-attr]
            self._transition(state, "finish", detail=d.reason)  # type: ignore[union-attr]

    def _block(self, state: EpisodeState, d_json: dict[str, Any], blocked: Blocked, labels: list[str]) -> None:
        self._emit(DecisionBlocked(state.step, phase=state.phase, decision=d_json, code=blocked.code.value, detail=blocked.detail, admissible=labels))

    def _run_skill(self, state: EpisodeState, skill: CompiledSkill, payload: dict[str, Any]) -> None:
        ctx = SkillContext(self, state, skill, payload)
        state.skill_calls[skill.name] += 1
        phase, t0 = state.phase, time.perf_counter()
        failure: Failure | None = None
        route = None
        try:
            result = skill.fn(ctx, **payload)
            route = getattr(result, "route", None)
            missing = [k for k in skill.post if k not in ctx.written]
            if missing:
                raise ContractViolation(f"postcondition of '{skill.name}': it did not write {missing}")
            if route is not None and route not in skill.routes:
                raise ContractViolation(f"'{skill.name}' requested route '{route}', which its contract does not declare")
        except Exception as e:  # every failure becomes evidence; the loop goes on
            failure = self._failure_from(state, skill, e)
            route = failure.route
        dt = time.perf_counter() - t0
        self.timers["skills"] += dt
        status = "ok" if failure is None else "failed"
        self._emit(SkillRan(state.step, phase=phase, skill=skill.name, status=status, writes=list(ctx.written), route=route, failure=failure.code if failure else None, seconds=dt))
        if failure is not None:
            self.record_failure(state, failure)
        if route is not None and state.done is None:
            self.take_route(state, route)

    def _failure_from(self, state: EpisodeState, skill: CompiledSkill, e: Exception) -> Failure:
        """Map an exception through the skill's failure mapping into explicit evidence."""
        if isinstance(e, SkillFailure):
            code, message, evidence, infra = e.code, str(e), dict(e.evidence), isinstance(e, InfraFailure)
        elif isinstance(e, ContractViolation):
            code, message, evidence, infra = "contract_violation", str(e), {}, False
        else:
            tb = traceback.format_exception(type(e), e, e.__traceback__)[-3:]
            code, message, evidence, infra = "skill_exception", f"{type(e).__name__}: {e}", {"traceback": "".join(tb)}, True
            log.warning("skill %s raised %s", skill.name, message)
        mapping = skill.spec.failures.get(code) or skill.spec.failures.get("default")
        route = mapping.route if mapping else None
        infra = infra or bool(mapping and mapping.infra)
        return Failure(state.step, skill.name, state.phase, code, infra, route, message, evidence)

    def record_failure(self, state: EpisodeState, failure: Failure) -> None:
        """Append failure evidence to the state and announce it (and store it, if the loop declares ``failure``)."""
        state.failures.append(failure)
        if FAILURE in state.store.dag.depends_on:
            self.write(state, FAILURE, failure, producer=failure.source)
        self._emit(FailureRecorded(failure.step, phase=failure.phase, source=failure.source, code=failure.code, infra=failure.infra, route=failure.route, message=failure.message, evidence=failure.evidence))

    # ------------------------------------------------------------ routes and transitions

    def take_route(self, state: EpisodeState, name: str, depth: int = 0) -> None:
        """Apply route ``name``: spend its budget (or fall back), run its effect, fire its transition."""
        if depth > len(self.compiled.routes):
            raise EskError(f"route redirects loop at '{name}'")
        route = self.compiled.routes[name]
        tried = {name}
        while route.budget and not state.budget_left(route.budget):
            fallback = route.on_exhausted if route.on_exhausted not in tried else None
            message = f"route '{route.name}': budget '{route.budget}' spent"
            self.record_failure(state, Failure(state.step, "runtime", state.phase, "budget_exhausted", False, fallback, message, {"budget": route.budget, "route": route.name}))
            if fallback is None:
                state.done = f"budget:{route.budget}"
                return
            route = self.compiled.routes[fallback]
            tried.add(fallback)
        if route.budget and route.budget != CHUNKS_PER_SUBGOAL:
            state.route_uses[route.budget] += 1
        if route.effect_fn is not None:
            try:
                redirect = route.effect_fn(EffectContext(self, state, route.name, route.effect_writes))
            except SkillFailure as e:
                self.record_failure(state, Failure(state.step, f"route:{route.name}", state.phase, e.code, False, None, str(e), dict(e.evidence)))
                return
            if redirect:
                self.take_route(state, redirect, depth + 1)
                return
        detail = f"requested {name}" if route.name != name else ""
        self._transition(state, f"route_{route.name}", route=route.name, detail=detail)

    def _transition(self, state: EpisodeState, trigger: str, route: str | None = None, detail: str = "") -> None:
        source = state.phase
        if not self.machine.fire(trigger):
            raise EskError(f"transition '{trigger}' from '{source}' refused after its guard held")
        state.phase = self.machine.state
        self._emit(PhaseChanged(state.step, trigger=trigger, source=source, dest=state.phase, route=route, detail=detail))
        if state.phase in TERMINALS:
            state.done = "finish" if state.phase == FINISH else "abort"

    def _advance_ok(self) -> bool:
        return self._state is not None and g_advance(self.compiled, self._state) is None

    def _finish_ok(self) -> bool:
        return self._state is not None and g_finish(self.compiled, self._state) is None

    # ------------------------------------------------------------ artifacts and action

    def write(self, state: EpisodeState, kind: str, value: Any, producer: str) -> Any:
        """Store an artifact and announce it (and whatever it made stale)."""
        before = self._fresh_dependents(state, kind)
        art = state.store.write(kind, value, producer, state.step)
        self._emit(ArtifactWritten(state.step, kind=kind, version=art.version, producer=producer, deps=dict(art.deps), world=art.world, summary=summarize(value), value=value))
        self._announce_stale(state, kind, before)
        return art

    def discard(self, state: EpisodeState, kind: str, producer: str) -> None:
        """Remove an artifact and announce it (and whatever went stale)."""
        before = self._fresh_dependents(state, kind)
        state.store.discard(kind)
        self._emit(ArtifactDiscarded(state.step, kind=kind, producer=producer))
        self._announce_stale(state, kind, before)

    def _fresh_dependents(self, state: EpisodeState, kind: str) -> frozenset[str]:
        store = state.store
        return frozenset(k for k in store.dag.dependents.get(kind, ()) if store.is_fresh(k))

    def _announce_stale(self, state: EpisodeState, kind: str, before: frozenset[str]) -> None:
        stale = state.store.stale_after(kind, before) if before else ()
        if stale:
            self._emit(Invalidated(state.step, cause=kind, stale=list(stale)))

    def act(self, state: EpisodeState, ctx: SkillContext, actions: Any, action_type: str | None) -> ExecutionReport:
        """Store the chunk, check ``R_act``, execute it step by step (the only call to ``env.step``)."""
        skill = ctx.skill
        actions = np.asarray(actions)
        if self.faults is not None:
            actions = self.fault(self.faults.corrupt(actions, state))
        kind = skill.chunk_artifact or "action_chunk"
        store = state.store
        chunk = ActionChunk(actions, action_type or self.action_spec.action_type, tuple((k, store.version(k)) for k in store.dag.depends_on[kind]))
        ctx.write(kind, chunk)
        blocked = r_act(chunk, self.action_spec, skill.max_horizon or 0, state, kind, self.env.steps)
        if blocked is not None:
            self._block(state, RunSkill(skill.name).to_dict(), blocked, [])
            raise ChunkRejected(blocked.code.value, blocked.detail)
        return self._execute(state, skill, chunk)

    def _execute(self, state: EpisodeState, skill: CompiledSkill, chunk: ActionChunk) -> ExecutionReport:
        env, executed, truncated = self.env, 0, False
        t0 = time.perf_counter()
        try:
            for action in chunk.actions:
                if env.steps >= env.max_steps:
                    truncated = True
                    break
                env.step(action)
                executed += 1
            if self.faults is not None and executed:
                self.fault(self.faults.after_chunk(env, state))
        finally:
            dt = time.perf_counter() - t0
            self.timers["env"] += dt
            if executed:
                state.store.world_changed(env.steps)
                state.count_chunk()
                subgoal = state.store.value(SUBGOAL)
                text = getattr(getattr(subgoal, "subgoal", None), "text", None)
                self._emit(ChunkExecuted(state.step, skill=skill.name, horizon=chunk.horizon, executed=executed, env_steps=env.steps, subgoal=text, seconds=dt))
        return ExecutionReport(chunk.horizon, executed, env.steps, truncated, dt)

    def fault(self, outcome: tuple[Any, tuple[str, str] | None]) -> Any:
        """Unpack a fault hook's ``(value, fired)`` and record what fired."""
        value, fired = outcome
        if fired and self._state is not None:
            self._emit(FaultInjected(self._state.step, kind=fired[0], detail=fired[1]))
        return value

    def _emit(self, event: Event) -> None:
        for obs in self._observers:
            obs.on_event(event)
