"""Registrations of the agentic layer (``embodiedskills.plugins`` entry point): ``verifier=learned``, ``scheduler=learned``.

The factories import torch only when called, so ``esk check verifier=learned`` stays light.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, PositiveInt

from engine import SCHEDULERS, VERIFIERS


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
