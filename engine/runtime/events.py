"""Typed loop events: what the runtime emits, what traces store, and what context is rebuilt from.

Every observer (trace writer, context builder, progress display, metrics) consumes the same stream, so
the compact context a scheduler sees live is exactly the one a dataset rebuilds from a trace.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

#: Version of the trace format; bump on incompatible changes.
SCHEMA_VERSION = 1


@dataclass(slots=True)
class Event:
    """Base class: ``type`` names the event in JSON."""

    type: ClassVar[str] = "event"
    step: int

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict (values of artifact events are encoded by the trace writer)."""
        out = {"type": self.type}
        for f in _FIELDS[type(self)]:
            out[f] = getattr(self, f)
        return out


@dataclass(slots=True)
class EpisodeStart(Event):
    """The first event of an episode (also the trace's header line)."""

    type: ClassVar[str] = "header"
    schema: int = SCHEMA_VERSION
    task: str = ""
    seed: int = 0
    instruction: str = ""
    loop: str = ""
    episode: int = 0
    meta: dict[str, Any] = field(default_factory=dict)


@dataclass(slots=True)
class DecisionMade(Event):
    """A scheduler's proposal, with the admissible set it was chosen from."""

    type: ClassVar[str] = "decision"
    phase: str = ""
    decision: dict[str, Any] = field(default_factory=dict)
    admissible: list[str] = field(default_factory=list)
    seconds: float = 0.0


@dataclass(slots=True)
class DecisionBlocked(Event):
    """A decision (or an action chunk) refused by a guard, with its typed code."""

    type: ClassVar[str] = "blocked"
    phase: str = ""
    decision: dict[str, Any] = field(default_factory=dict)
    code: str = ""
    detail: str = ""
    admissible: list[str] = field(default_factory=list)


@dataclass(slots=True)
class SkillRan(Event):
    """A skill finished (ok or failed), with what it wrote and the route it requested."""

    type: ClassVar[str] = "skill"
    phase: str = ""
    skill: str = ""
    status: str = "ok"
    writes: list[str] = field(default_factory=list)
    route: str | None = None
    failure: str | None = None
    seconds: float = 0.0


@dataclass(slots=True)
class ArtifactWritten(Event):
    """A new artifact version with its provenance; ``value`` is the live object (encoded when traced)."""

    type: ClassVar[str] = "artifact"
    kind: str = ""
    version: int = 0
    producer: str = ""
    deps: dict[str, int] = field(default_factory=dict)
    world: int = 0
    summary: Any = None
    value: Any = None


@dataclass(slots=True)
class ArtifactDiscarded(Event):
    """The current artifact of ``kind`` was removed (e.g. a replan discards the plan)."""

    type: ClassVar[str] = "discarded"
    kind: str = ""
    producer: str = ""


@dataclass(slots=True)
class Invalidated(Event):
    """Artifacts that went stale because ``cause`` got a new version."""

    type: ClassVar[str] = "invalidated"
    cause: str = ""
    stale: list[str] = field(default_factory=list)


@dataclass(slots=True)
class ChunkExecuted(Event):
    """An action chunk passed ``R_act`` and was executed: the world changed."""

    type: ClassVar[str] = "chunk"
    skill: str = ""
    horizon: int = 0
    executed: int = 0
    env_steps: int = 0
    subgoal: str | None = None
    seconds: float = 0.0


@dataclass(slots=True)
class FaultInjected(Event):
    """A configured fault fired (a corrupted chunk, a stale observation, a perturbation)."""

    type: ClassVar[str] = "fault"
    kind: str = ""
    detail: str = ""


@dataclass(slots=True)
class FailureRecorded(Event):
    """Explicit failure evidence (agent or infrastructure)."""

    type: ClassVar[str] = "failure"
    phase: str = ""
    source: str = ""
    code: str = ""
    infra: bool = False
    route: str | None = None
    message: str = ""
    evidence: dict[str, Any] = field(default_factory=dict)
    subgoal: str | None = None  # the active subgoal's text when it was recorded


@dataclass(slots=True)
class PhaseChanged(Event):
    """A machine transition: advance, a route, or finish."""

    type: ClassVar[str] = "transition"
    trigger: str = ""
    source: str = ""
    dest: str = ""
    route: str | None = None
    detail: str = ""


@dataclass(slots=True)
class EpisodeEnd(Event):
    """The last event: why the episode ended and the terminal evaluator's verdict."""

    type: ClassVar[str] = "end"
    reason: str = ""
    success: bool | None = None
    env_steps: int = 0
    stats: dict[str, Any] = field(default_factory=dict)


@dataclass(slots=True)
class ModelCalled(Event):
    """A call a component made to a model behind it (a policy server, a VLM): the audit trail.

    ``request`` summarises what was asked (arrays by shape, prompts as text), ``reply`` is the raw answer
    (cut when long), ``error`` the failure code when the call failed or its reply was unusable.
    """

    type: ClassVar[str] = "model_call"
    component: str = ""
    model: str = ""
    request: dict[str, Any] = field(default_factory=dict)
    reply: Any = None
    seconds: float = 0.0
    tokens: dict[str, int] = field(default_factory=dict)
    attempts: int = 1
    error: str | None = None


EVENT_TYPES: dict[str, type[Event]] = {
    cls.type: cls
    for cls in (
        EpisodeStart,
        DecisionMade,
        DecisionBlocked,
        SkillRan,
        ArtifactWritten,
        ArtifactDiscarded,
        Invalidated,
        ChunkExecuted,
        FaultInjected,
        FailureRecorded,
        PhaseChanged,
        EpisodeEnd,
        ModelCalled,
    )
}
_FIELDS: dict[type[Event], tuple[str, ...]] = {cls: tuple(f.name for f in dataclasses.fields(cls)) for cls in EVENT_TYPES.values()}


def event_from_dict(data: dict[str, Any]) -> Event:
    """Rebuild a typed event from its JSON form; raise ``ValueError`` on an unknown type."""
    cls = EVENT_TYPES.get(data.get("type", ""))
    if cls is None:
        raise ValueError(f"unknown event type {data.get('type')!r}")
    return cls(**{k: v for k, v in data.items() if k != "type"})
