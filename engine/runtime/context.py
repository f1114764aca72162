"""The compact context ``C_t = Ψ(x, z_t, M_t, H_t)`` (paper eq. 2), built from the event stream.

The builder is an observer: it sees the same events a trace stores and nothing else, so replaying a trace
through a fresh builder gives, decision for decision, the context the scheduler saw live — what a component
is trained on is exactly what it sees when deployed. It keeps the full plan, the active subgoal, artifact
summaries with freshness, recent errors and a bounded ordered history; older history is compressed into
counts.
"""

from __future__ import annotations

import json
from collections import Counter, deque
from collections.abc import Iterator
from typing import Any

from engine.compile.compiled import CompiledLoop
from engine.runtime.artifacts import Artifact, ArtifactStore
from engine.runtime.events import (
    ArtifactDiscarded,
    ArtifactWritten,
    ChunkExecuted,
    DecisionBlocked,
    DecisionMade,
    EpisodeStart,
    Event,
    FailureRecorded,
    PhaseChanged,
    SkillRan,
)


class ContextBuilder:
    """Maintains what Ψ needs from events; :meth:`build` returns the context as a JSON-able dict."""

    def __init__(self, compiled: CompiledLoop, instruction: str = "") -> None:
        self.compiled = compiled
        roles = compiled.roles
        self._plan_kind, self._subgoal_kind, self._chunk_budget = roles.plan, roles.subgoal, roles.chunk_budget
        self.history_budget = compiled.spec.context.history
        self.error_budget = compiled.spec.context.errors
        self._pending: list[Event] = []
        self.reset(instruction)

    def reset(self, instruction: str = "") -> None:
        """Start a new episode."""
        self.instruction = instruction
        self.phase = self.compiled.start
        self.store = ArtifactStore(self.compiled.dag)  # values are summaries
        self.history: deque[dict[str, Any]] = deque()
        self.dropped: Counter[str] = Counter()
        self.errors: deque[dict[str, Any]] = deque(maxlen=self.error_budget)
        self.route_uses: Counter[str] = Counter()
        self.chunks_on: tuple[int, int] = (-1, 0)  # (subgoal version, chunks)

    # ------------------------------------------------------------ events

    def on_event(self, ev: Event) -> None:
        """Queue one event; queued events are folded in when the context is next built (the rule
        scheduler never asks, so the loop's per-step path does no context work for it)."""
        if type(ev) is EpisodeStart:
            self._pending.clear()
        if type(ev) in _HANDLERS:
            self._pending.append(ev)

    def _fold(self) -> None:
        for ev in self._pending:
            _HANDLERS[type(ev)](self, ev)
        self._pending.clear()

    def _start(self, ev: EpisodeStart) -> None:
        self.reset(ev.instruction)

    def _decision(self, ev: DecisionMade) -> None:
        if len(self.history) >= self.history_budget:
            old = self.history.popleft()
            self.dropped[old["outcome"].split(":")[0]] += 1
        self.history.append({"step": ev.step, "phase": ev.phase, "decision": _label(ev.decision), "outcome": "ok"})

    def _blocked(self, ev: DecisionBlocked) -> None:
        if self.history and self.history[-1]["step"] == ev.step:
            self.history[-1]["outcome"] = f"blocked:{ev.code}"
        self.errors.append({"step": ev.step, "kind": "blocked", "code": ev.code, "detail": ev.detail})

    def _skill(self, ev: SkillRan) -> None:
        if self.history and self.history[-1]["step"] == ev.step:
            entry = self.history[-1]
            entry["outcome"] = "ok" if ev.status == "ok" else f"failed:{ev.failure}"
            if ev.route:
                entry["route"] = ev.route

    def _artifact(self, ev: ArtifactWritten) -> None:
        self.store.restore(Artifact(ev.kind, ev.version, ev.summary, ev.producer, ev.step, tuple(ev.deps.items()), ev.world))

    def _discarded(self, ev: ArtifactDiscarded) -> None:
        self.store.discard(ev.kind)

    def _chunk(self, ev: ChunkExecuted) -> None:
        version = self._subgoal_version()
        seen, n = self.chunks_on
        self.chunks_on = (version, n + 1 if seen == version else 1)
        self.store.world_changed(ev.env_steps)

    def _failure(self, ev: FailureRecorded) -> None:
        self.errors.append(
            {"step": ev.step, "kind": "infra" if ev.infra else "failure", "code": ev.code, "source": ev.source, "detail": ev.message}
        )

    def _transition(self, ev: PhaseChanged) -> None:
        self.phase = ev.dest
        route = self.compiled.routes.get(ev.route) if ev.route else None
        if route is not None and route.budget and route.budget != self._chunk_budget:
            self.route_uses[route.budget] += 1

    def _subgoal_version(self) -> int:
        return self.store.version(self._subgoal_kind) if self._subgoal_kind else 0

    # ------------------------------------------------------------ output

    def build(self, step: int, admissible: list[str] | None = None) -> dict[str, Any]:
        """Ψ at loop step ``step`` as a dict: instruction, phase, plan with statuses, subgoal, artifacts,
        errors, history, budgets (and the admissible set, when given)."""
        self._fold()
        plan = (self.store.value(self._plan_kind) if self._plan_kind else None) or {}
        active = self.store.value(self._subgoal_kind) if self._subgoal_kind else None
        active_index = active.get("index") if isinstance(active, dict) else None
        ctx: dict[str, Any] = {
            "instruction": self.instruction,
            "phase": self.phase,
            "step": step,
            "plan": [
                {"index": i, "text": t, "status": "active" if i == active_index and s == "pending" else s}
                for i, (t, s) in enumerate(zip(plan.get("subgoals", []), plan.get("status", []), strict=False))
            ],
            "subgoal": active,
            "artifacts": {k: self._artifact_entry(k) for k in self.store.kinds()},
            "errors": list(self.errors),
            "history": [dict(h) for h in self.history],
            "history_dropped": dict(self.dropped),
            "budgets": self._budgets(step),
        }
        if admissible is not None:
            ctx["admissible"] = list(admissible)
        return ctx

    def _artifact_entry(self, kind: str) -> dict[str, Any]:
        art = self.store.get(kind)
        assert art is not None  # kinds() lists only existing artifacts
        return {
            "version": art.version,
            "fresh": self.store.is_fresh(kind),
            "producer": art.producer,
            "step": art.step,
            "summary": art.value,
        }

    def _budgets(self, step: int) -> dict[str, dict[str, int]]:
        out = {}
        for name, limit in sorted(self.compiled.budgets.items()):
            if name == "steps":
                used = step
            elif name == self._chunk_budget:
                version, n = self.chunks_on
                used = n if version == self._subgoal_version() else 0
                active = self.store.value(self._subgoal_kind) if self._subgoal_kind else None
                limit = int(active.get("budget") or limit) if isinstance(active, dict) else limit  # the planner's
            else:
                used = self.route_uses[name]
            out[name] = {"used": used, "limit": limit}
        return out


_HANDLERS: dict[type, Any] = {
    EpisodeStart: ContextBuilder._start,
    DecisionMade: ContextBuilder._decision,
    DecisionBlocked: ContextBuilder._blocked,
    SkillRan: ContextBuilder._skill,
    ArtifactWritten: ContextBuilder._artifact,
    ArtifactDiscarded: ContextBuilder._discarded,
    ChunkExecuted: ContextBuilder._chunk,
    FailureRecorded: ContextBuilder._failure,
    PhaseChanged: ContextBuilder._transition,
}


def _label(decision: dict[str, Any]) -> str:
    kind = decision.get("kind")
    if kind == "run_skill":
        return f"run:{decision.get('skill')}"
    return str(kind)


def to_prompt(ctx: dict[str, Any]) -> str:
    """Render Ψ as prompt text for a language model (same content as the dict, readable order)."""
    lines = [f"Task: {ctx['instruction']}", f"Phase: {ctx['phase']} (step {ctx['step']})", "Plan:"]
    for item in ctx["plan"]:
        mark = {"done": "x", "active": ">", "skipped": "-"}.get(item["status"], " ")
        lines.append(f"  [{mark}] {item['index']}. {item['text']}")
    if ctx["subgoal"]:
        lines.append(f"Active subgoal: {ctx['subgoal'].get('text')}")
    lines.append("Artifacts:")
    for kind, art in ctx["artifacts"].items():
        state = "fresh" if art["fresh"] else "STALE"
        lines.append(
            f"  {kind} v{art['version']} ({state}, by {art['producer']} at step {art['step']}): {json.dumps(art['summary'], default=str)}"
        )
    if ctx["errors"]:
        lines.append("Recent errors:")
        lines.extend(f"  step {e['step']}: {e['kind']} {e['code']} {e.get('detail', '')}".rstrip() for e in ctx["errors"])
    if ctx["history_dropped"]:
        lines.append("Earlier: " + ", ".join(f"{n} {k}" for k, n in sorted(ctx["history_dropped"].items())))
    lines.append("Recent decisions:")
    for h in ctx["history"]:
        route = f" -> {h['route']}" if "route" in h else ""
        lines.append(f"  {h['step']} [{h['phase']}] {h['decision']}: {h['outcome']}{route}")
    lines.append("Budgets: " + ", ".join(f"{k} {v['used']}/{v['limit']}" for k, v in ctx["budgets"].items()))
    if "admissible" in ctx:
        lines.append("Admissible: " + ", ".join(ctx["admissible"]))
    return "\n".join(lines)


def replay(compiled: CompiledLoop, events: list[Event]) -> Iterator[tuple[dict[str, Any], DecisionMade]]:
    """Rebuild, for every decision in a trace, the context its scheduler saw (for training datasets)."""
    builder = ContextBuilder(compiled)
    for ev in events:
        if isinstance(ev, DecisionMade):
            yield builder.build(ev.step, ev.admissible), ev
        builder.on_event(ev)
