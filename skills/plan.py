"""Plan: build the ordered subgoal plan, select the active subgoal."""

from __future__ import annotations

from engine.errors import SkillFailure
from engine.registry import SKILLS
from engine.runtime.skill_context import SkillContext
from engine.types import ActiveSubgoal, Plan


@SKILLS.register("build_plan")
def build_plan(ctx: SkillContext) -> None:
    """Ask the planner for subgoals (the template planner uses the task's plan template)."""
    if ctx.planner is None:
        raise SkillFailure("planner_unavailable", "no planner is configured")
    obs = ctx.read("observation", None)
    subgoals = ctx.planner.plan(ctx.instruction, ctx.env.plan_template, obs.data if obs is not None else {})
    if not subgoals:
        raise SkillFailure("empty_plan", "the planner returned no subgoals")
    ctx.write("plan", Plan(tuple(subgoals)))


@SKILLS.register("select_subgoal")
def select_subgoal(ctx: SkillContext) -> None:
    """Activate the first pending subgoal of the plan."""
    plan: Plan = ctx.read("plan")
    index = plan.next_pending()
    if index is None:
        raise SkillFailure("plan_complete", "every subgoal is done or skipped")
    ctx.write("subgoal", ActiveSubgoal(index, plan.subgoals[index]))
