"""The AgentLoop (paper Algorithm 1): propose, guard, dispatch, route — under a step budget.

Per step: build the admissible set ``A_t``, ask the scheduler for ``d_t``, check its guard, then run the
skill, advance, finish, or record a blocked decision; a skill's result may request a route. The running
episode (its state, store writes, failure evidence, chunk execution, events) belongs to an
:class:`~engine.runtime.episode.Episode`; the loop decides, the episode records.
"""

from __future__ import annotations

import functools
import itertools
import logging
import time
import traceback
from collections import Counter
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from engine.compile.compiled import CompiledLoop, CompiledSkill
from engine.errors import EskError, InfraFailure, SkillFailure
from engine.record.stats import EpisodeStats
from engine.runtime.components import Actor, EnvAdapter, Planner, Scheduler, Verifier
from engine.runtime.context import ContextBuilder, to_prompt
from engine.runtime.decisions import AdvanceStage, Decision, FinishRun, RunSkill
from engine.runtime.episode import Episode
from engine.runtime.events import DecisionMade, EpisodeEnd, EpisodeStart, Event, FaultInjected, ModelCalled, PhaseChanged, SkillRan
from engine.runtime.guards import admissible, guard
from engine.runtime.skill_context import ContractViolation, EffectContext, EnvView, SkillContext
from engine.spec.loop import FINISH, TERMINALS
from engine.types import Failure

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


class DecisionView:
    """What a scheduler is given at step t: phase, admissible set, and Ψ on demand."""

    def __init__(self, loop: AgentLoop, episode: Episode, options: tuple[Decision, ...]) -> None:
        state = episode.state
        self.step = state.step
        self.phase = state.phase
        self.admissible = options
        self.compiled = loop.compiled
        self.store = state.store
        self.instruction = state.instruction
        self._context = loop.context

    def context(self) -> dict[str, Any]:
        """The compact context Ψ at this step."""
        return self._context.build(self.step, [d.label() for d in self.admissible])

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
            "failures_by_verb": s["failures_by_verb"],
            "infra_by_code": s["infra_by_code"],
            "routes": s["routes"],
            "verdicts": s["verdicts"],
            "transitions": s["transitions"],
            "faults": s["faults"],
            "trace": self.trace,
            **self.extra,
        }


class AgentLoop:
    """Runs episodes of a compiled loop against an environment with a scheduler and components.

    ``strict`` re-raises an exception a skill raised that is not one of the contract's failures (a
    ``TypeError``, a ``KeyError``): a bug then fails the run instead of passing as an infra failure.
    ``timers`` is where timing wrappers (assembled by the runner) add the env's and components' time.
    """

    def __init__(
        self,
        compiled: CompiledLoop,
        env: EnvAdapter,
        scheduler: Scheduler,
        *,
        actor: Actor | None = None,
        verifier: Verifier | None = None,
        planner: Planner | None = None,
        observers: Sequence[Any] = (),
        strict: bool = False,
        timers: Counter[str] | None = None,
        action_spec: Any = None,
    ) -> None:
        self.compiled = compiled
        self.env = env
        self.scheduler = scheduler
        self.components = {"actor": actor, "verifier": verifier, "planner": planner}
        self.action_spec = action_spec or getattr(actor, "action_spec", None) or env.action_spec
        self.strict = strict
        self.timers: Counter[str] = timers if timers is not None else Counter()
        self.context = ContextBuilder(compiled)
        self.base_observers = list(observers)
        self.env_view = EnvView(env)
        self._sinks: list[Callable[[Event], None]] = []  # the observers' on_event, bound once per episode
        self._request_ids = itertools.count(1)  # unique across this loop's episodes
        self._episode: Episode | None = None
        self._dispatch = compiled.dispatch
        self._budget_steps = compiled.budgets["steps"]
        self._plan_kind = compiled.roles.plan
        for role, component in (("scheduler", scheduler), ("actor", actor), ("verifier", verifier), ("planner", planner)):
            if hasattr(component, "bind_trace"):  # components that call models report each call (the audit trail)
                component.bind_trace(functools.partial(self._model_called, role))

    # ------------------------------------------------------------ episode

    def run_episode(self, seed: int, *, episode: int = 0, observers: Iterable[Any] = ()) -> EpisodeResult:
        """Run one episode from ``seed`` to finish, abort, time-out or step budget."""
        stats = EpisodeStats(self.compiled.roles.recovery_phase)
        self._sinks = [o.on_event for o in (self.context, stats, *self.base_observers, *observers)]
        self.timers.clear()
        t_start = time.perf_counter()
        ep = self._episode = Episode(self.compiled, self.env, self.action_spec, self._emit, self._request_ids.__next__)
        state = ep.state
        reset_failure = self._reset(seed, ep)
        self._emit(
            EpisodeStart(
                0, task=self.env.task_name, seed=seed, instruction=self.env.instruction, loop=self.compiled.spec.name, episode=episode
            )
        )
        if reset_failure is not None:
            ep.record_failure(reset_failure)
            state.done = "infra"
        env, budget = self.env, self._budget_steps
        while state.done is None:
            if state.step >= budget:
                state.done = "budget:steps"
            elif env.steps >= env.max_steps:
                state.done = "time"
            else:
                self._decide(ep)
                state.step += 1
        success = self._evaluate(ep)
        return self._finish_episode(ep, stats, seed, episode, success, time.perf_counter() - t_start)

    def _reset(self, seed: int, ep: Episode) -> Failure | None:
        try:
            self.env.reset(seed)
        except InfraFailure as e:
            return Failure(0, "env", ep.state.phase, e.code, True, None, str(e), dict(e.evidence))
        ep.state.instruction = self.env.instruction
        self.env_view.refresh()
        for component in (self.scheduler, *self.components.values()):
            if component is not None and hasattr(component, "reset"):
                component.reset(seed)
        return None

    def _evaluate(self, ep: Episode) -> bool:
        try:
            return bool(self.env.evaluate())
        except InfraFailure as e:
            state = ep.state
            ep.record_failure(Failure(state.step, "env", state.phase, e.code, True, None, str(e), dict(e.evidence)))
            return False

    def _finish_episode(self, ep: Episode, stats: EpisodeStats, seed: int, episode: int, success: bool, wall: float) -> EpisodeResult:
        state = ep.state
        plan = state.store.value(self._plan_kind) if self._plan_kind else None
        done, total = plan.progress if plan is not None else (0, 0)
        timers = dict(self.timers)
        timers["engine"] = max(0.0, wall - sum(v for k, v in timers.items() if k != "skills"))
        result = EpisodeResult(
            episode,
            seed,
            success,
            state.done or "",
            self.env.steps,
            wall,
            stats.to_dict(),
            timers,
            done,
            total,
            extra={"finish_reason": state.finish_reason},
        )
        self._emit(EpisodeEnd(state.step, reason=result.reason, success=success, env_steps=self.env.steps, stats=result.to_summary()))
        return result

    # ------------------------------------------------------------ one decision: propose → guard → dispatch

    def _decide(self, ep: Episode) -> None:
        state = ep.state
        options = admissible(self.compiled, state)
        phase, generation = state.phase, state.store.generation
        labels = [o.label() for o in options]
        state.admissible = tuple(labels)
        t0 = time.perf_counter()
        try:
            d = self.scheduler.propose(DecisionView(self, ep, options))
        except Exception as e:  # noqa: BLE001 - a scheduler that cannot answer (a server down) ends the episode as infra
            ep.record_failure(
                Failure(
                    state.step, "scheduler", state.phase, getattr(e, "code", "scheduler_failed"), True, None, f"{type(e).__name__}: {e}"
                )
            )
            state.done = "infra"
            return
        finally:
            self.timers["scheduler"] += time.perf_counter() - t0
        dt = time.perf_counter() - t0
        d_json = d.to_dict() if isinstance(d, RunSkill | AdvanceStage | FinishRun) else {"kind": "invalid", "repr": repr(d)[:200]}
        self._emit(DecisionMade(state.step, phase=state.phase, decision=d_json, admissible=labels, seconds=dt))
        unchanged = state.phase == phase and state.store.generation == generation  # the scheduler changed nothing
        payload, blocked = guard(self.compiled, state, d, options if unchanged else ())
        if blocked is not None:
            ep.block(d_json, blocked)
        elif isinstance(d, RunSkill):
            self._run_skill(ep, self.compiled.skills[d.skill], payload or {})
        elif isinstance(d, AdvanceStage):
            self._transition(ep, "advance")
        else:
            state.finish_reason = d.reason  # type: ignore[union-attr]
            self._transition(ep, "finish", detail=d.reason)  # type: ignore[union-attr]

    def _run_skill(self, ep: Episode, skill: CompiledSkill, payload: dict[str, Any]) -> None:
        state = ep.state
        ctx = SkillContext(ep, skill, payload, self.env_view, self.components)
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
            if self.strict and not isinstance(e, EskError):
                raise
            failure = self._failure_from(state, skill, e)
            route = failure.route
        dt = time.perf_counter() - t0
        self.timers["skills"] += dt
        status = "ok" if failure is None else "failed"
        self._emit(
            SkillRan(
                state.step,
                phase=phase,
                skill=skill.name,
                status=status,
                writes=list(ctx.written),
                route=route,
                failure=failure.code if failure else None,
                seconds=dt,
            )
        )
        if failure is not None:
            ep.record_failure(failure)
        if route is not None and state.done is None:
            self.take_route(ep, route)

    @staticmethod
    def _failure_from(state: Any, skill: CompiledSkill, e: Exception) -> Failure:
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

    # ------------------------------------------------------------ routes and transitions

    def take_route(self, ep: Episode, name: str, depth: int = 0) -> None:
        """Apply route ``name``: spend its budget (or fall back), run its effect, fire its transition."""
        if depth > len(self.compiled.routes):
            raise EskError(f"route redirects loop at '{name}'")
        state = ep.state
        route = self.compiled.routes[name]
        tried = {name}
        while route.budget and not state.budget_left(route.budget):
            fallback = route.on_exhausted if route.on_exhausted not in tried else None
            message = f"route '{route.name}': budget '{route.budget}' spent"
            ep.record_failure(
                Failure(
                    state.step,
                    "runtime",
                    state.phase,
                    "budget_exhausted",
                    False,
                    fallback,
                    message,
                    {"budget": route.budget, "route": route.name},
                )
            )
            if fallback is None:
                state.done = f"budget:{route.budget}"
                return
            route = self.compiled.routes[fallback]
            tried.add(fallback)
        if route.budget and not state.counts_chunks(route.budget):
            state.route_uses[route.budget] += 1
        if route.effect_fn is not None:
            try:
                redirect = route.effect_fn(EffectContext(ep, route.name, route.effect_writes))
            except SkillFailure as e:
                ep.record_failure(Failure(state.step, f"route:{route.name}", state.phase, e.code, False, None, str(e), dict(e.evidence)))
                return
            if redirect:
                self.take_route(ep, redirect, depth + 1)
                return
        detail = f"requested {name}" if route.name != name else ""
        self._transition(ep, f"route_{route.name}", route=route.name, detail=detail)

    def _transition(self, ep: Episode, trigger: str, route: str | None = None, detail: str = "") -> None:
        """Move along a compiled edge (a table lookup: the guards already held; the ``transitions`` machine
        is built from the same edges for checking and drawing, not consulted per decision)."""
        state = ep.state
        source = state.phase
        dest = self._dispatch.get((source, trigger))
        if dest is None:
            raise EskError(f"no transition '{trigger}' from phase '{source}' (compiled graph and runtime disagree)")
        state.phase = dest
        self._emit(PhaseChanged(state.step, trigger=trigger, source=source, dest=dest, route=route, detail=detail))
        if dest in TERMINALS:
            state.done = "finish" if dest == FINISH else "abort"

    # ------------------------------------------------------------ events

    def note_fault(self, kind: str, detail: str) -> None:
        """Record that an injected fault fired (fault wrappers call this)."""
        if self._episode is not None:
            self._emit(FaultInjected(self._episode.state.step, kind=kind, detail=detail))

    def _model_called(self, component: str, record: dict[str, Any]) -> None:
        """Announce one call a component made to a model (a ``model_call`` event)."""
        self._emit(ModelCalled(self._episode.state.step if self._episode is not None else 0, component=component, **record))

    def _emit(self, event: Event) -> None:
        for on_event in self._sinks:
            on_event(event)
