"""Registrations of the built-in components: planner, actors and verifiers.

Factories are light: each imports its implementation (and MuJoCo, where that needs it) only when called,
so validating a config that names them imports nothing heavy.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, PositiveInt

from engine.registry import ACTORS, PLANNERS, VERIFIERS
from policies.planners import TemplateParams, TemplatePlanner, make_template_planner
from policies.schedule import ScheduleVerifier


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ExpertParams(_Params):
    """The scripted expert's settings."""

    horizon: PositiveInt = Field(16, description="actions per chunk")


class OracleParams(_Params):
    """The oracle verifier's settings."""

    max_chunks: PositiveInt = Field(12, description="chunks on one subgoal before it reports no progress")
    patience: PositiveInt = Field(4, description="chunks in a row without getting 5 mm closer to the target before no_progress")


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

    return OracleVerifier(env, max_chunks=params.max_chunks, patience=params.patience)


@VERIFIERS.register("schedule", params=ScheduleParams, routes=("advance", "continue", "finish"))
def make_schedule(params: ScheduleParams, env: Any) -> ScheduleVerifier:
    """Advance after a fixed number of chunks, judging nothing."""
    return ScheduleVerifier(
        params.chunks or {}, params.default, fill=params.fill, max_steps=getattr(env, "max_steps", 0), horizon=params.horizon
    )
