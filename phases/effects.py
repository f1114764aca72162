"""Route effects: what taking a route does to the plan before the loop re-enters a phase.

``fn(ctx: EffectContext) -> str | None``: a returned route name redirects (e.g. ``next_subgoal`` past the
last subgoal redirects to ``finish``). Each registration declares the kinds it writes, whether it is
*bounded* (it consumes the plan, so a cycle through it ends), and where it may redirect.
"""

from __future__ import annotations

from engine.errors import SkillFailure
from engine.registry import EFFECTS
from engine.runtime.skill_context import EffectContext
from engine.types import ActiveSubgoal, Plan


def _plan_and_active(ctx: EffectContext) -> tuple[Plan, ActiveSubgoal]:
    plan, active = ctx.read("plan"), ctx.read("subgoal")
    if plan is None or active is None:
        raise SkillFailure("no_plan", f"route '{ctx.route}' needs a plan and an active subgoal")
    return plan, active


def _move_on(ctx: EffectContext, status: str) -> str | None:
    plan, active = _plan_and_active(ctx)
    plan = plan.with_status(active.index, status)
    ctx.write("plan", plan)
    nxt = plan.next_pending(active.index)
    if nxt is None:
        nxt = plan.next_pending()
    if nxt is None:
        return "finish"
    ctx.write("subgoal", ActiveSubgoal(nxt, plan.subgoals[nxt]))
    return None


@EFFECTS.register("next_subgoal", writes=("plan", "subgoal"), bounded=True, redirects=("finish",))
def next_subgoal(ctx: EffectContext) -> str | None:
    """Mark the active subgoal done and activate the next pending one (finish when none is left)."""
    return _move_on(ctx, "done")


@EFFECTS.register("skip_subgoal", writes=("plan", "subgoal"), bounded=True, redirects=("finish",))
def skip_subgoal(ctx: EffectContext) -> str | None:
    """Give up on the active subgoal and move on to the next pending one."""
    return _move_on(ctx, "skipped")


@EFFECTS.register("complete_subgoal", writes=("plan",), bounded=True)
def complete_subgoal(ctx: EffectContext) -> None:
    """Mark the active subgoal done (the verifier judged the last one complete: the run finishes)."""
    plan, active = ctx.read("plan"), ctx.read("subgoal")
    if plan is not None and active is not None and plan.status[active.index] != "done":
        ctx.write("plan", plan.with_status(active.index, "done"))


@EFFECTS.register("retry_subgoal", writes=("subgoal",))
def retry_subgoal(ctx: EffectContext) -> None:
    """Start the active subgoal over: a new version, so its chunk budget and dependents reset."""
    _, active = _plan_and_active(ctx)
    ctx.write("subgoal", ActiveSubgoal(active.index, active.subgoal))


@EFFECTS.register("insert_subgoals", writes=("plan", "subgoal"))
def insert_subgoals(ctx: EffectContext) -> None:
    """Insert the recovery's subgoals before the active one and activate the first of them."""
    plan, active = _plan_and_active(ctx)
    texts = list(getattr(ctx.read("recovery"), "insert", ()) or ())
    if not texts:
        raise SkillFailure("nothing_to_insert", "the recovery names no subgoals to insert")
    plan = plan.inserted(active.index, texts)
    ctx.write("plan", plan)
    ctx.write("subgoal", ActiveSubgoal(active.index, plan.subgoals[active.index]))


@EFFECTS.register("discard_plan", writes=("plan",))
def discard_plan(ctx: EffectContext) -> None:
    """Throw the plan away so the plan phase builds a new one (the active subgoal goes stale with it)."""
    ctx.discard("plan")
