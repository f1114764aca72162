"""Registrations of this package (through the ``embodiedskills.plugins`` entry point): the learned actor.

The factory imports torch only when called, so ``esk check actor=learned`` stays light.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field, PositiveInt

from engine import ACTORS


class LearnedParams(BaseModel):
    """``actor=learned actor.checkpoint=PATH``."""

    model_config = ConfigDict(extra="forbid")
    checkpoint: str = Field(..., description="a checkpoint dir written by `esk train` (model.safetensors + config.json)")
    horizon: PositiveInt = Field(16, description="actions per chunk (at most the model's chunk length)")
    threads: PositiveInt = Field(1, description="torch CPU threads for inference")


@ACTORS.register("learned", params=LearnedParams)
def make_learned(params: LearnedParams, env: Any) -> Any:
    """The learned actor: no privileged state (``needs_world`` is false)."""
    from learning.actor import LearnedActor

    return LearnedActor.load(params.checkpoint, horizon=params.horizon, threads=params.threads, env=env)
