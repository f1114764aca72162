"""Registrations of this package (through the ``embodiedskills.plugins`` entry point): the learned actor.

The factory imports torch only when called, so ``esk check actor=learned`` stays light.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveInt, model_validator

from engine import ACTORS, ConfigError


class LearnedParams(BaseModel):
    """``actor=learned actor.checkpoint=PATH`` (and ``actor.task_checkpoint=PATH`` for the w/o Subtask ablation)."""

    model_config = ConfigDict(extra="forbid")
    checkpoint: str = Field(..., description="a checkpoint dir written by `esk train` (model.safetensors + config.json)")
    task_checkpoint: str | None = Field(
        None, description="the actor for instruction-only requests (ablation=no_subtask): trained with learner.conditioning=task"
    )
    conditioning: Literal["subgoal", "task"] = Field(
        "subgoal", description="what the loop tells the actor (conf/actor/learned.yaml reads it from the execute skill)"
    )
    horizon: PositiveInt = Field(16, description="actions per chunk (at most the model's chunk length)")
    threads: PositiveInt = Field(1, description="torch CPU threads for inference")
    goal_verbs: dict[str, list[Literal["arm", "fingers"]]] | None = Field(
        None,
        description="with a hand-goal checkpoint (learner.waypoint): per subgoal verb, what follows the goal (arm, "
        "fingers); verbs not named act with the predicted chunk; null: learning.goal.GOAL_VERBS; {}: never",
    )

    @model_validator(mode="after")
    def _fits_the_requests(self) -> LearnedParams:
        """Checked when the config is validated (``esk check``, before a sweep starts), not after a run dir is written."""
        self.path()
        return self

    def path(self) -> str:
        """The checkpoint that answers the loop's requests. A subgoal-trained actor never gets instruction-only
        requests: it was not trained on them and would act on them, wrongly, without a word of warning."""
        if self.conditioning == "subgoal":
            return self.checkpoint
        path = self.task_checkpoint or self.checkpoint
        trained = _trained_on(path)
        if trained in (None, "task"):  # None: unreadable, and loading it gives the precise error
            return path
        told = "the loop tells the actor only the instruction (conditioning: task, as ablation=no_subtask sets)"
        if self.task_checkpoint is None:
            message = f"not set, and {told}, which actor.checkpoint was not trained on (learner.conditioning={trained})"
        else:
            message = f"{path} was trained with learner.conditioning={trained}, and {told}"
        raise ConfigError(
            "actor.task_checkpoint",
            message,
            value=self.task_checkpoint,
            hint="set actor.task_checkpoint=DIR to a checkpoint of `esk train learner.conditioning=task` on the same data",
        )


@ACTORS.register("learned", params=LearnedParams)
def make_learned(params: LearnedParams, env: Any) -> Any:
    """The learned actor: no privileged state (``needs_world`` is false)."""
    from learning.actor import LearnedActor

    return LearnedActor.load(params.path(), horizon=params.horizon, threads=params.threads, env=env, goal_verbs=params.goal_verbs)


def _trained_on(path: str) -> str | None:
    """The conditioning a checkpoint was trained with (``subgoal`` for checkpoints older than the key); ``None``
    where its config.json is unreadable."""
    try:
        return str(json.loads((Path(path) / "config.json").read_text(encoding="utf-8")).get("conditioning", "subgoal"))
    except (OSError, ValueError, AttributeError):
        return None
