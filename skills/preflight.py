"""Preflight: is the active subgoal ready for a physical action? (robot state, grounding, actor, time)."""

from __future__ import annotations

from pydantic import Field

from engine.errors import InfraFailure, SkillFailure
from engine.lazy import np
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


class ReadinessParams(UnboundParams):
    """``check_readiness``'s params."""

    max_joint_speed: float = Field(100.0, gt=0, description="rad/s (or m/s) above which a `*joints_vel` reading means the physics diverged")


def robot_state_ok(obs: Observation) -> bool:
    """Every float reading is finite."""
    return all(np.isfinite(v).all() for v in obs.features.values() if np.asarray(v).dtype.kind == "f")


def diverged(obs: Observation, max_joint_speed: float) -> dict[str, float]:
    """Joints moving faster than a physical robot can — the simulation diverged (key -> speed; empty if none)."""
    out = {}
    for key, value in obs.data.items():
        if not key.endswith("joints_vel"):
            continue
        a = np.abs(np.asarray(value, dtype=float))
        if a.size and np.isfinite(a).all() and a.max() > max_joint_speed:
            out[key] = float(a.max())
    return out


@SKILLS.register("check_readiness", params=ReadinessParams)
def check_readiness(ctx: SkillContext) -> None:
    """Run the preflight checks and write the readiness report; raise the first failure's code."""
    active: ActiveSubgoal = ctx.read("subgoal")
    obs: Observation = ctx.read("observation")
    entities = ctx.env.entities()
    unbound = set(ctx.params["allow_unbound"])
    speeds = diverged(obs, ctx.params["max_joint_speed"])
    if speeds:
        ctx.write("readiness", Readiness(False, {"physics_sane": False}, "physics_sane"))
        raise InfraFailure(
            "physics_diverged", f"joints faster than {ctx.params['max_joint_speed']} rad/s: the simulation diverged", speeds=speeds
        )
    checks = {
        "robot_state_ok": robot_state_ok(obs),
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
