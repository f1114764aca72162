"""Registrations of the agentic layer (``embodiedskills.plugins`` entry point): ``verifier=learned``, ``scheduler=learned``,
``planner=learned``.

The factories import torch only when called, so ``esk check verifier=learned`` stays light.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, PositiveInt

from engine import PLANNERS, SCHEDULERS, VERIFIERS


class LearnedVerifierParams(BaseModel):
    """``verifier=learned verifier.checkpoint=PATH``."""

    model_config = ConfigDict(extra="forbid")
    checkpoint: str = Field(..., description="a checkpoint dir written by `esk train learner=verifier`")
    threads: PositiveInt = Field(1, description="torch CPU threads for inference")


class LearnedSchedulerParams(BaseModel):
    """``scheduler=learned scheduler.checkpoint=PATH``."""

    model_config = ConfigDict(extra="forbid")
    checkpoint: str = Field(..., description="a checkpoint dir written by `esk train learner=scheduler`")
    mask: bool = Field(True, description="restrict the output to the admissible set (false: the guards block what it proposes)")
    sample: bool = Field(False, description="sample decisions from the softmax instead of taking the most likely")
    temperature: float = Field(1.0, gt=0, description="softmax temperature when sampling")
    threads: PositiveInt = Field(1, description="torch CPU threads for inference")


@VERIFIERS.register("learned", params=LearnedVerifierParams, routes=("advance", "continue", "recover", "finish"))
def make_learned_verifier(params: LearnedVerifierParams, env: Any) -> Any:
    """The learned verifier: no privileged state (``needs_world`` is false)."""
    from learning.agentic.deploy import LearnedVerifier

    return LearnedVerifier.load(params.checkpoint, threads=params.threads)


@SCHEDULERS.register("learned", params=LearnedSchedulerParams)
def make_learned_scheduler(params: LearnedSchedulerParams, compiled: Any, seed: int) -> Any:
    """The learned scheduler over Ψ."""
    from learning.agentic.deploy import LearnedScheduler

    return LearnedScheduler.load(
        params.checkpoint,
        compiled,
        mask=params.mask,
        sample=params.sample,
        temperature=params.temperature,
        seed=seed,
        threads=params.threads,
    )


class LearnedPlannerParams(BaseModel):
    """``planner=learned planner.checkpoint=PATH``."""

    model_config = ConfigDict(extra="forbid")
    checkpoint: str = Field(..., description="a checkpoint dir written by `esk train learner=planner`")
    budgets: bool = Field(True, description="give each subgoal the chunk budget the model predicts (false: the loop's own)")
    threads: PositiveInt = Field(1, description="torch CPU threads for inference")


@PLANNERS.register("learned", params=LearnedPlannerParams)
def make_learned_planner(params: LearnedPlannerParams, env: Any) -> Any:
    """The learned planner: instruction + first observation → subgoals with chunk budgets (no template, no privileged state)."""
    from learning.agentic.planner import LearnedPlanner

    return LearnedPlanner.load(params.checkpoint, threads=params.threads, budgets=params.budgets)
