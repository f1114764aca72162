"""Verify: judge the active subgoal from evidence captured after the latest chunk; pick the route."""

from __future__ import annotations

from engine.errors import InfraFailure
from engine.registry import SKILLS
from engine.runtime.skill_context import SkillContext, SkillResult
from engine.types import ActiveSubgoal, Observation, Verification, VerifyRequest


@SKILLS.register("verify_progress")
def verify_progress(ctx: SkillContext) -> SkillResult:
    """Ask the verifier about the active subgoal; record failures as evidence; request its route."""
    if ctx.verifier is None:
        raise InfraFailure("verifier_unavailable", "no verifier is configured")
    active: ActiveSubgoal = ctx.read("subgoal")
    obs: Observation = ctx.read("observation")
    plan = ctx.read("plan")
    request = VerifyRequest(
        instruction=ctx.instruction,
        subgoal=active.subgoal,
        observation=obs.data,
        chunks_on_subgoal=ctx.chunks_on_subgoal,
        plan=tuple(plan.subgoals) if plan is not None else (),
        subgoal_index=active.index,
        world=ctx.env.world() if getattr(ctx.verifier, "needs_world", False) else None,
    )
    verdict = ctx.verifier.verify(request)
    if verdict.failure:
        ctx.note_failure(verdict.failure, f"verifier: '{active.subgoal.text}' {verdict.failure}", **dict(verdict.evidence))
    ctx.write(
        "verification",
        Verification(
            verdict.route, verdict.done, active.index, ctx.chunks_on_subgoal, active.subgoal.text, verdict.failure, dict(verdict.evidence)
        ),
    )
    return SkillResult(route=verdict.route)
