"""Planners: turn the instruction into ordered subgoals."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from engine.lazy import np
from engine.types import Subgoal


class TemplatePlanner:
    """The task's own plan template, parsed into subgoals (the paper's task-template planner)."""

    def plan(self, instruction: str, template: Sequence[str], observation: Mapping[str, np.ndarray]) -> list[Subgoal]:
        """Every template line as a subgoal, in order."""
        return [Subgoal.parse(t) for t in template]
