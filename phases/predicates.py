"""Predicates for ``requires:`` and ``exit:`` lists: ``fn(state, **args) -> bool``.

They read the episode state only; none has side effects.
"""

from __future__ import annotations

from engine.registry import PREDICATES
from engine.runtime.state import EpisodeState


@PREDICATES.register("exists")
def exists(state: EpisodeState, kind: str) -> bool:
    """An artifact of ``kind`` exists, fresh or not."""
    return state.store.has(kind)


@PREDICATES.register("fresh")
def fresh(state: EpisodeState, kind: str) -> bool:
    """An artifact of ``kind`` exists and is fresh."""
    return state.store.is_fresh(kind)


@PREDICATES.register("readiness_passed")
def readiness_passed(state: EpisodeState, kind: str = "readiness") -> bool:
    """The readiness report is fresh and says every preflight check passed."""
    return state.store.is_fresh(kind) and bool(getattr(state.store.value(kind), "passed", False))


@PREDICATES.register("has_pending_subgoal")
def has_pending_subgoal(state: EpisodeState, kind: str = "plan") -> bool:
    """The plan has a subgoal that is neither done nor skipped."""
    plan = state.store.value(kind)
    return plan is not None and plan.next_pending() is not None


@PREDICATES.register("budget_left")
def budget_left(state: EpisodeState, budget: str) -> bool:
    """The named budget allows one more use."""
    return budget in state.compiled.budgets and state.budget_left(budget)


@PREDICATES.register("failure_recorded")
def failure_recorded(state: EpisodeState) -> bool:
    """There is failure evidence for recovery to work from."""
    return state.last_failure is not None
