"""Registrations of the built-in components: planner, actors and verifiers.

Factories are light: each imports its implementation (and MuJoCo, where that needs it) only when called,
so validating a config that names them imports nothing heavy.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, PositiveInt

from engine.registry import ACTORS, PLANNERS, VERIFIERS
from policies.planners import TemplatePlanner


class _Params(BaseModel):
    model_config = ConfigDict(extra="forbid")


class ExpertParams(_Params):
    """The scripted expert's settings."""

    horizon: PositiveInt = Field(16, description="actions per chunk")


class OracleParams(_Params):
    """The oracle verifier's settings."""

    max_chunks: PositiveInt = Field(12, description="chunks on one subgoal before it reports no progress")


@PLANNERS.register("template", params=_Params)
def make_template_planner(params: _Params, env: Any) -> TemplatePlanner:
    """The task's plan template as the plan."""
    return TemplatePlanner()


@ACTORS.register("expert", params=ExpertParams)
def make_expert(params: ExpertParams, env: Any) -> Any:
    """The subgoal-conditioned scripted expert (privileged state, open-loop chunks)."""
    from policies.expert import ScriptedExpert

    actor = ScriptedExpert(env, horizon_default=params.horizon)
    actor.horizon = params.horizon
    return actor


@VERIFIERS.register("oracle", params=OracleParams, routes=("advance", "continue", "recover", "finish"))
def make_oracle(params: OracleParams, env: Any) -> Any:
    """Subgoal completion read from physics."""
    from policies.oracle import OracleVerifier

    return OracleVerifier(env, max_chunks=params.max_chunks)
