"""The runtime state ``s_t = (z_t, M_t, H_t)`` of one episode, kept apart from the frozen compiled loop.

Guards and predicates read it; only the :class:`~engine.runtime.episode.Episode` that owns it changes it.
The loop's vocabulary (which kind is the subgoal, which budget counts chunks) comes from the loop's
declared ``roles``, never from names built into the runtime.
"""

from __future__ import annotations

from collections import Counter

from engine.compile.compiled import CompiledLoop
from engine.runtime.artifacts import ArtifactStore
from engine.types import Failure

__all__ = ["EpisodeState", "Failure"]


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
        self.admissible: tuple[str, ...] = ()  # labels of A_t at the current step (recorded with blocks)
        self._subgoal_kind = compiled.roles.subgoal
        self._chunk_budget = compiled.roles.chunk_budget
        self._chunk_key = -1
        self._chunks_on_key = 0
        self.done: str | None = None  # why the episode ended: finish, abort, budget, time
        self.finish_reason = ""  # what the scheduler said when it proposed FinishRun

    def _subgoal_version(self) -> int:
        return self.store.version(self._subgoal_kind) if self._subgoal_kind else 0

    @property
    def chunks_on_subgoal(self) -> int:
        """Chunks executed since the active subgoal artifact (the ``subgoal`` role) last changed."""
        return self._chunks_on_key if self._chunk_key == self._subgoal_version() else 0

    def count_chunk(self) -> None:
        """Record one executed chunk against the current subgoal version."""
        key = self._subgoal_version()
        if key != self._chunk_key:
            self._chunk_key, self._chunks_on_key = key, 0
        self._chunks_on_key += 1
        self.chunks += 1

    def counts_chunks(self, budget: str | None) -> bool:
        """Whether ``budget`` is the loop's chunk budget (it counts chunks, not route uses)."""
        return budget is not None and budget == self._chunk_budget

    def budget_used(self, budget: str) -> int:
        """How much of ``budget`` is spent."""
        return self.chunks_on_subgoal if self.counts_chunks(budget) else self.route_uses[budget]

    def budget_limit(self, budget: str) -> int:
        """The limit of ``budget``: for the chunk budget, the active subgoal's own (``budget`` of the ``subgoal``
        role's value, set by the planner) when it has one, else the declared one."""
        if self.counts_chunks(budget) and self._subgoal_kind:
            own = getattr(self.store.value(self._subgoal_kind), "budget", None)
            if own is not None:
                return int(own)
        return self.compiled.budgets[budget]

    def budget_left(self, budget: str) -> bool:
        """Whether ``budget`` allows one more use."""
        return self.budget_used(budget) < self.budget_limit(budget)

    @property
    def last_failure(self) -> Failure | None:
        """The most recent failure evidence, if any."""
        return self.failures[-1] if self.failures else None
