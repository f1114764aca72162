"""Preflight: is the active subgoal ready for a physical action? (robot state, grounding, actor, time)."""

from __future__ import annotations

import numpy as np

from engine.errors import InfraFailure, SkillFailure
from engine.registry import SKILLS
from engine.runtime.skill_context import SkillContext
from engine.types import ActiveSubgoal, Observation, Readiness
from skills.observe import UnboundParams

#: Failure code for each check, in the order they are reported.
_CODES = {
    "robot_state_ok": "robot_state_invalid",
    "subgoal_grounded": "subgoal_unknown",
    "time_left": "time_exhausted",
    "actor_available": "actor_unavailable",
}


@SKILLS.register("check_readiness", params=UnboundParams)
def check_readiness(ctx: SkillContext) -> None:
    """Run the preflight checks and write the readiness report; raise the first failure's code."""
    active: ActiveSubgoal = ctx.read("subgoal")
    obs: Observation = ctx.read("observation")
    entities = ctx.env.entities()
    unbound = set(ctx.params["allow_unbound"])
    checks = {
        "robot_state_ok": all(np.isfinite(v).all() for v in obs.features.values() if np.asarray(v).dtype.kind == "f"),
        "subgoal_grounded": all(a in entities or a in unbound for a in active.subgoal.args),
        "time_left": ctx.env.steps < ctx.env.max_steps,
        "actor_available": ctx.actor is not None and bool(ctx.actor.available()),
    }
    failed = next((name for name, ok in checks.items() if not ok), None)
    ctx.write("readiness", Readiness(failed is None, checks, failed))
    if failed == "actor_available":
        raise InfraFailure(_CODES[failed], "the actor cannot serve requests")
    if failed is not None:
        raise SkillFailure(_CODES[failed], f"preflight check '{failed}' failed for '{active.subgoal.text}'")
