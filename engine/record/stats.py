"""Per-episode counters, folded from events (an observer: it never changes the loop)."""

from __future__ import annotations

from collections import Counter
from typing import Any

from engine.runtime.events import (
    ArtifactWritten,
    ChunkExecuted,
    DecisionBlocked,
    DecisionMade,
    Event,
    FailureRecorded,
    FaultInjected,
    PhaseChanged,
    SkillRan,
)
from engine.types import Subgoal, Verification


class EpisodeStats:
    """Counts decisions, blocks by code, chunks, failures (agent vs infra), routes, transitions, verdicts."""

    def __init__(self, recovery_phase: str | None = "recover") -> None:
        self.recovery_phase = recovery_phase  # the loop's ``roles.recovery_phase``
        self.decisions = 0
        self.blocked: Counter[str] = Counter()
        self.chunks = 0
        self.chunk_steps = 0
        self.failures: Counter[str] = Counter()
        self.failures_by_verb: Counter[str] = Counter()  # "verb code": the verb of the subgoal active at the failure
        self.infra: Counter[str] = Counter()
        self.routes: Counter[str] = Counter()
        self.transitions: Counter[str] = Counter()  # "source>trigger>dest"
        self.phase_entries: Counter[str] = Counter()
        self.skills: Counter[str] = Counter()
        self.faults: Counter[str] = Counter()
        self.verdicts: Counter[str] = Counter()

    def on_event(self, ev: Event) -> None:
        """Fold one event."""
        fold = _FOLD.get(type(ev))
        if fold is not None:
            fold(self, ev)

    def _decision(self, ev: DecisionMade) -> None:
        self.decisions += 1

    def _blocked(self, ev: DecisionBlocked) -> None:
        self.blocked[ev.code] += 1

    def _chunk(self, ev: ChunkExecuted) -> None:
        self.chunks += 1
        self.chunk_steps += ev.executed

    def _failure(self, ev: FailureRecorded) -> None:
        (self.infra if ev.infra else self.failures)[ev.code] += 1
        if not ev.infra:
            verb = Subgoal.parse(ev.subgoal).verb if (ev.subgoal or "").strip() else "-"
            self.failures_by_verb[f"{verb} {ev.code}"] += 1

    def _skill(self, ev: SkillRan) -> None:
        self.skills[f"{ev.skill}:{ev.status}"] += 1

    def _fault(self, ev: FaultInjected) -> None:
        self.faults[ev.kind] += 1

    def _artifact(self, ev: ArtifactWritten) -> None:
        if isinstance(ev.value, Verification):  # a verdict, whatever the loop calls its kind
            route = ev.summary.get("route") if isinstance(ev.summary, dict) else None
            if route:
                self.verdicts[route] += 1

    def _transition(self, ev: PhaseChanged) -> None:
        self.transitions[f"{ev.source}>{ev.trigger}>{ev.dest}"] += 1
        self.phase_entries[ev.dest] += 1
        if ev.route:
            self.routes[ev.route] += 1

    def to_dict(self) -> dict[str, Any]:
        """JSON form for summaries."""
        return {
            "decisions": self.decisions,
            "blocked": sum(self.blocked.values()),
            "blocked_by_code": dict(self.blocked),
            "chunks": self.chunks,
            "recoveries": self.phase_entries.get(self.recovery_phase, 0) if self.recovery_phase else 0,
            "infra_failures": sum(self.infra.values()),
            "infra_by_code": dict(self.infra),
            "agent_failures": sum(self.failures.values()),
            "failures_by_code": dict(self.failures),
            "failures_by_verb": dict(self.failures_by_verb),
            "routes": dict(self.routes),
            "transitions": dict(self.transitions),
            "verdicts": dict(self.verdicts),
            "faults": dict(self.faults),
        }


_FOLD: dict[type, Any] = {
    DecisionMade: EpisodeStats._decision,
    DecisionBlocked: EpisodeStats._blocked,
    ChunkExecuted: EpisodeStats._chunk,
    FailureRecorded: EpisodeStats._failure,
    PhaseChanged: EpisodeStats._transition,
    SkillRan: EpisodeStats._skill,
    FaultInjected: EpisodeStats._fault,
    ArtifactWritten: EpisodeStats._artifact,
}
