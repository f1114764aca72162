"""Registrations of the built-in components: planner, actors and verifiers.

Factories are light: each imports its implementation (and MuJoCo, where that needs it) only when called,
so validating a config that names them imports nothing heavy.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, PositiveFloat, PositiveInt

from engine.registry import ACTORS, PLANNERS, VERIFIERS
from policies.planners import TemplateParams, TemplatePlanner, make_template_planner
from policies.schedule import ScheduleVerifier
from policies.tolerances import DEFAULT as TOL


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ExpertParams(_Params):
    """The scripted expert's settings."""

    horizon: PositiveInt = Field(16, description="actions per chunk")


class ToleranceParams(_Params):
    """The oracle's completion tolerances (defaults: the scripted expert's, ``policies.tolerances``)."""

    xy: PositiveFloat = Field(TOL.xy, description="pinch to hover pose, horizontally, for approach (m)")
    z: PositiveFloat = Field(TOL.z, description="pinch to hover pose vertically (approach) and to retreat height (m)")
    yaw: PositiveFloat = Field(TOL.yaw, description="hand to grasp orientation for descend (rad)")
    hover_yaw: PositiveFloat = Field(TOL.hover_yaw, description="hand to grasp orientation at the hover pose, for approach (rad)")
    fine_xy: PositiveFloat = Field(TOL.fine_xy, description="pinch to grasp pose (descend); object over its target (carry, lower) (m)")
    fine_z: PositiveFloat = Field(TOL.fine_z, description="pinch to grasp height (descend); object at resting height (lower) (m)")
    rest_speed: PositiveFloat = Field(TOL.rest_speed, description="an object slower than this rests, for release and place (m/s)")
    settled_fingers: PositiveFloat = Field(
        TOL.settled_fingers, description="fingers slower than this have stopped closing, for grasp (rad/s)"
    )


class OracleParams(_Params):
    """The oracle verifier's settings."""

    max_chunks: PositiveInt = Field(12, description="chunks on one subgoal before it reports no progress")
    patience: PositiveInt = Field(4, description="chunks in a row without getting 5 mm closer to the target before no_progress")
    tolerances: ToleranceParams = Field(default_factory=ToleranceParams, description="completion tolerances (calibrate per actor)")


class ScheduleParams(_Params):
    """Chunks per subgoal verb for the schedule verifier (no_verify / one_chunk ablations)."""

    chunks: dict[str, PositiveInt] | None = Field(None, description="reference chunks per subgoal verb (null: every verb gets `default`)")
    default: PositiveInt = Field(2, description="reference chunks for verbs not listed")
    fill: bool = Field(False, description="share the episode's whole budget (max_steps // horizon chunks) in proportion")
    horizon: PositiveInt = Field(16, description="the actor's chunk length, for fill")


@PLANNERS.register("template", params=TemplateParams)
def make_template(params: TemplateParams, env: Any) -> TemplatePlanner:
    """The task's plan template as the plan (chunk budgets per subgoal from ``planner.budgets``)."""
    return make_template_planner(params, env)


@ACTORS.register("expert", params=ExpertParams)
def make_expert(params: ExpertParams, env: Any) -> Any:
    """The subgoal-conditioned scripted expert (privileged state, open-loop chunks); a world with its own
    privileged expert (``env.make_expert``, e.g. the toy world) provides it."""
    if hasattr(env, "make_expert"):
        return env.make_expert(params.horizon)
    from policies.expert import ScriptedExpert

    actor = ScriptedExpert(env, horizon_default=params.horizon)
    actor.horizon = params.horizon
    return actor


@VERIFIERS.register("oracle", params=OracleParams, routes=("advance", "continue", "recover", "finish"))
def make_oracle(params: OracleParams, env: Any) -> Any:
    """Subgoal completion read from physics (or from the world's own ``env.make_oracle``)."""
    if hasattr(env, "make_oracle"):
        return env.make_oracle(max_chunks=params.max_chunks)
    from policies.oracle import OracleVerifier

    return OracleVerifier(env, max_chunks=params.max_chunks, patience=params.patience, tolerances=params.tolerances.model_dump())


@VERIFIERS.register("schedule", params=ScheduleParams, routes=("advance", "continue", "finish"))
def make_schedule(params: ScheduleParams, env: Any) -> ScheduleVerifier:
    """Advance after a fixed number of chunks, judging nothing."""
    return ScheduleVerifier(
        params.chunks or {}, params.default, fill=params.fill, max_steps=getattr(env, "max_steps", 0), horizon=params.horizon
    )
