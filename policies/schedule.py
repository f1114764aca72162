"""A verifier that checks nothing: it advances after a predetermined number of chunks per subgoal.

This is the *no_verify* and *one_chunk* ablations of the paper (§5.5): the reference subgoal sequence is
kept, but progress is never judged — each subgoal gets its scheduled chunks, then the next one starts.
With ``fill``, the whole action budget of the episode (``max_steps // horizon`` chunks) is shared out
over the plan in proportion to the reference chunk counts, so the ablation keeps the total budget.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from engine.types import Subgoal, Verdict, VerifyRequest


class ScheduleVerifier:
    """``advance`` once a subgoal has had its scheduled chunks; ``finish`` after the last subgoal."""

    needs_world = False

    def __init__(self, chunks: Mapping[str, int], default: int, *, fill: bool = False, max_steps: int = 0, horizon: int = 16) -> None:
        self.chunks = dict(chunks)
        self.default = int(default)
        self.fill = fill
        self.total = max(1, max_steps // max(1, horizon)) if fill else 0
        self._cache: dict[tuple[str, ...], list[int]] = {}

    def weight(self, verb: str) -> int:
        """Reference chunks for a subgoal with this verb."""
        return int(self.chunks.get(verb, self.default))

    def schedule(self, plan: Sequence[Subgoal]) -> list[int]:
        """Chunks per subgoal of ``plan`` (largest-remainder share of the total when filling)."""
        key = tuple(s.text for s in plan)
        if key not in self._cache:
            weights = [self.weight(s.verb) for s in plan]
            if not self.fill or not weights:
                self._cache[key] = weights
            else:
                exact = [self.total * w / sum(weights) for w in weights]
                alloc = [max(1, int(x)) for x in exact]
                by_remainder = sorted(range(len(exact)), key=lambda i: exact[i] - int(exact[i]), reverse=True)
                for i in by_remainder[: max(0, self.total - sum(alloc))]:
                    alloc[i] += 1
                self._cache[key] = alloc
        return self._cache[key]

    def verify(self, request: VerifyRequest) -> Verdict:
        """Continue until the subgoal's share is spent, without looking at the evidence."""
        plan = request.plan or (request.subgoal,)
        index = min(request.subgoal_index, len(plan) - 1)
        scheduled = self.schedule(plan)[index]
        if request.chunks_on_subgoal < scheduled:
            return Verdict("continue", evidence={"scheduled": scheduled})
        last = request.subgoal_index >= len(plan) - 1
        return Verdict("finish" if last else "advance", done=False, evidence={"scheduled": scheduled})
