"""The runtime state ``s_t = (z_t, M_t, H_t)`` of one episode, kept apart from the frozen compiled loop."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from engine.runtime.artifacts import ArtifactStore
from engine.compile.compiled import CompiledLoop

#: The artifact kind holding the active subgoal; chunk budgets count per version of it.
SUBGOAL = "subgoal"
#: The artifact kind holding the plan (with statuses); summaries report progress through it.
PLAN = "plan"
#: The artifact kind the runtime writes every failure into, if the loop declares it (recovery depends on it).
FAILURE = "failure"
#: Budget name counting chunks executed on the active subgoal (every other budget counts route uses).
CHUNKS_PER_SUBGOAL = "chunks_per_subgoal"


@dataclass(frozen=True, slots=True)
class Failure:
    """Explicit failure evidence: what failed, why, whose fault, and where the contract routes it."""

    step: int
    source: str  # the skill (or "verifier") that reported it
    phase: str
    code: str
    infra: bool
    route: str | None = None
    message: str = ""
    evidence: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "step": self.step,
            "source": self.source,
            "phase": self.phase,
            "code": self.code,
            "infra": self.infra,
            "route": self.route,
            "message": self.message,
            "evidence": self.evidence,
        }


class EpisodeState:
    """Mutable state of one episode: phase, artifact store, failures, counters."""

    def __init__(self, compiled: CompiledLoop, instruction: str = "") -> None:
        self.compiled = compiled
        self.instruction = instruction
        self.phase = compiled.start
        self.step = 0
        self.store = ArtifactStore(compiled.dag)
        self.failures: list[Failure] = []
        self.route_uses: Counter[str] = Counter()  # by budget name
        self.skill_calls: Counter[str] = Counter()
        self.chunks = 0
        self._chunk_key = -1
        self._chunks_on_key = 0
        self.done: str | None = None  # why the episode ended: finish, abort, budget, time
        self.finish_reason = ""  # what the scheduler said when it proposed FinishRun

    @property
    def chunks_on_subgoal(self) -> int:
        """Chunks executed since the active subgoal artifact last changed."""
        return self._chunks_on_key if self._chunk_key == self.store.version(SUBGOAL) else 0

    def count_chunk(self) -> None:
        """Record one executed chunk against the current subgoal version."""
        key = self.store.version(SUBGOAL)
        if key != self._chunk_key:
            self._chunk_key, self._chunks_on_key = key, 0
        self._chunks_on_key += 1
        self.chunks += 1

    def budget_used(self, budget: str) -> int:
        """How much of ``budget`` is spent."""
        return self.chunks_on_subgoal if budget == CHUNKS_PER_SUBGOAL else self.route_uses[budget]

    def budget_left(self, budget: str) -> bool:
        """Whether ``budget`` allows one more use."""
        return self.budget_used(budget) < self.compiled.budgets[budget]

    @property
    def last_failure(self) -> Failure | None:
        """The most recent failure evidence, if any."""
        return self.failures[-1] if self.failures else None
