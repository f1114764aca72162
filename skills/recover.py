"""Recover: turn failure evidence into a revised execution context and a safe re-entry route."""

from __future__ import annotations

from enum import Enum

from pydantic import BaseModel, ConfigDict, Field

from engine.registry import SKILLS
from engine.runtime.skill_context import SkillContext, SkillResult
from engine.types import ActiveSubgoal, Plan, Recovery

#: Strategies, each taken through the loop route of the same name.
STRATEGIES = ("retry", "regrasp", "replan", "reobserve", "skip", "abort")
Strategy = Enum("Strategy", {s: s for s in STRATEGIES}, type=str)


class RecoverParams(BaseModel):
    """``recover``'s params."""

    model_config = ConfigDict(extra="forbid")
    strategies: dict[str, Strategy] = Field({}, description="failure code -> strategy (a `default` entry for the rest)")
    regrasp_from: str = Field("approach", description="regrasp redoes the subgoals from the last one with this verb on the same object")


@SKILLS.register("recover", params=RecoverParams)
def recover(ctx: SkillContext) -> SkillResult:
    """Map the latest failure code to a strategy (``params.strategies``, with a ``default``) and route there."""
    failure = ctx.read("failure", None) or ctx.last_failure
    code = failure.code if failure else "unknown"
    strategies = {k: v.value for k, v in ctx.params["strategies"].items()}
    strategy = strategies.get(code, strategies.get("default", "retry"))
    insert: tuple[str, ...] = ()
    if strategy == "regrasp":
        insert = regrasp_subgoals(ctx.read("plan"), ctx.read("subgoal"), ctx.params["regrasp_from"])
        if not insert:
            strategy = "retry"  # nothing earlier to redo: try the subgoal again
    ctx.write("recovery", Recovery(strategy, code, insert, failure.source if failure else ""))
    return SkillResult(route=strategy)


def regrasp_subgoals(plan: Plan, active: ActiveSubgoal, from_verb: str) -> tuple[str, ...]:
    """The subgoals from the last ``from_verb`` on the active subgoal's object up to (not including) it."""
    obj = active.subgoal.object
    for j in range(active.index, -1, -1):
        sg = plan.subgoals[j]
        if sg.verb == from_verb and sg.object == obj:
            return tuple(s.text for s in plan.subgoals[j : active.index])
    return ()
