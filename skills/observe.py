"""Observe: capture the sensors, ground the task's names in the scene, keep a world-state summary."""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from engine.errors import SkillFailure
from engine.lazy import np
from engine.registry import SKILLS
from engine.runtime.skill_context import SkillContext
from engine.types import Observation, Subgoal
from skills.memory import MemoryParams, remember


class UnboundParams(BaseModel):
    """Params of the skills that check names against the scene."""

    model_config = ConfigDict(extra="forbid")
    allow_unbound: list[str] = Field([], description="plan names that need no scene entity (e.g. remembered places)")


@SKILLS.register("capture_observation")
def capture_observation(ctx: SkillContext) -> None:
    """Read every sensor now, stamped with the env step."""
    ctx.write("observation", ctx.env.capture())


@SKILLS.register("ground_objects", params=UnboundParams)
def ground_objects(ctx: SkillContext) -> None:
    """Bind every name the plan template mentions to a scene entity and to the sensor keys that report it.

    The value is ``{name: {"kind": kind, "sensors": [observation keys]}}``: ``brick`` →
    ``brick/position``, ``brick/orientation``…; a region → ``green_zone/center``, ``green_zone/half``. A vision
    observation binds no pose key (the entity must be found in pixels). Names the scene lacks fail.
    """
    entities = ctx.env.entities()
    obs: Observation = ctx.read("observation")
    names: dict[str, dict[str, Any]] = {}
    missing = []
    for text in ctx.env.plan_template:
        for arg in Subgoal.parse(text).args:
            if arg in entities:
                names[arg] = {"kind": entities[arg], "sensors": sorted(k for k in obs.data if k.startswith(f"{arg}/"))}
            elif arg not in ctx.params["allow_unbound"]:
                missing.append(arg)
    if missing:
        raise SkillFailure("grounding_failed", f"the scene has no {sorted(set(missing))}", missing=sorted(set(missing)))
    ctx.write("grounding", names)


@SKILLS.register("update_world_state", params=MemoryParams)
def update_world_state(ctx: SkillContext) -> None:
    """Summarize the grounded entities' observed features; remember what was first seen and what names no
    sensor reports stand for (a cue's zone, an object's start place: :mod:`skills.memory`)."""
    obs: Observation = ctx.read("observation")
    grounding: dict[str, dict[str, Any]] = ctx.read("grounding")
    previous: dict[str, Any] | None = ctx.read("world_state")
    now = {name: _features_of(obs, name) for name in grounding}
    first = dict(previous["first_seen"]) if previous else {}
    for name, feats in now.items():
        if feats and name not in first:
            first[name] = feats
    memory = remember(previous.get("memory") if previous else None, obs.features, grounding, first, ctx.params, obs.step)
    ctx.write("world_state", {"step": obs.step, "entities": now, "first_seen": first, "memory": memory})


def _features_of(obs: Observation, name: str) -> dict[str, np.ndarray]:
    prefix = f"{name}/"
    return {k[len(prefix) :]: np.array(v, copy=True) for k, v in obs.features.items() if k.startswith(prefix)}
