"""Registration of the dm_control env adapter (the factory imports the simulator only when called)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveInt

from engine.registry import ENVS
from envs.perturb import PARAMS as PERTURB_PARAMS
from envs.physical import notes as physical_notes
from envs.task_spec import TaskSpec, validate_task


def _task_reference() -> str:
    from envs.reference import task_reference

    return task_reference()


#: The arena cameras ``env.cameras`` may name: dm_control manipulation's own (``envs.render`` adds a missing one).
CAMERA_NAMES = ("front_close", "front_far", "top_down", "left_close", "right_close")


class DmControlParams(BaseModel):
    """How the dm_control world is built."""

    model_config = ConfigDict(extra="forbid")
    vision: bool = Field(False, description="add camera images to observations")
    image_size: PositiveInt = 84
    render_quality: Literal["fast", "default"] = Field("fast", description="fast: no shadows, reflections or multisampling")
    cameras: list[Literal[CAMERA_NAMES]] = Field(  # type: ignore[valid-type]
        ["front_close"], description="arena cameras rendered with vision (dm_control manipulation's own)"
    )
    prop_features: bool | None = Field(None, description="include object and region poses in the observations (null: unless vision)")


@ENVS.register(
    "dm_control",
    params=DmControlParams,
    validate_task=validate_task,
    perturbations=("drop_held", "push", "diverge"),
    fault_params=PERTURB_PARAMS,
    task_reference=_task_reference,
    task_notes=physical_notes,
    default_world=True,
)
def make_dm_control(params: DmControlParams, task: TaskSpec) -> Any:
    """A dm_control manipulation task behind the EnvAdapter protocol."""
    from envs import make_env

    return make_env(
        task,
        vision=params.vision,
        image_size=params.image_size,
        render_quality=params.render_quality,
        cameras=tuple(params.cameras),
        prop_features=params.prop_features,
    )
