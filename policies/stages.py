"""Task-level stage inference: which plan subgoal is active, judged from the world state alone.

Used when the expert is conditioned on the whole task (``request.subgoal is None``). The tracker keeps one
index per episode: it advances past subgoals that are done and falls back to the last ``approach`` of the
same object when the object was lost, so a learned actor's missing subgoal input is the only difference.
"""

from __future__ import annotations

from collections.abc import Sequence

from engine.types import Subgoal
from policies import checks
from policies import geometry as geo


class StageTracker:
    """Remembers the active subgoal index of the current episode (reset when ``world.episode`` changes)."""

    def __init__(self, params: geo.Params) -> None:
        self.params = params
        self._episode: int | None = None
        self._index = 0

    def current(self, world, plan: Sequence[Subgoal]) -> Subgoal:
        """The subgoal to work on now."""
        if world.episode != self._episode or world.step == 0:
            self._episode, self._index = world.episode, 0
        plan = tuple(plan)
        while self._index < len(plan) - 1:
            subgoal = plan[self._index]
            if checks.failure(world, subgoal, plan, self._index) is not None:
                self._index = _restart(plan, self._index)
                break
            if not checks.is_done(world, subgoal, self.params, plan, self._index):
                break
            self._index += 1
        return plan[self._index]


def _restart(plan: Sequence[Subgoal], index: int) -> int:
    """Index of the last ``approach`` (else ``grasp``) of the same object at or before ``index``."""
    obj = plan[index].object
    for verb in ("approach", "grasp"):
        for i in range(index, -1, -1):
            if plan[i].object == obj and plan[i].verb == verb:
                return i
    return 0
