"""Observe: capture the sensors, ground the task's names in the scene, keep a world-state summary."""

from __future__ import annotations

from typing import Any

import numpy as np

from engine.errors import SkillFailure
from engine.registry import SKILLS
from engine.runtime.skill_context import SkillContext
from engine.types import Observation, Subgoal


@SKILLS.register("capture_observation")
def capture_observation(ctx: SkillContext) -> None:
    """Read every sensor now, stamped with the env step."""
    ctx.write("observation", ctx.env.capture())


@SKILLS.register("ground_objects")
def ground_objects(ctx: SkillContext) -> None:
    """Bind every name the plan template mentions to a scene entity; fail on names the scene lacks."""
    entities = ctx.env.entities()
    names: dict[str, str] = {}
    missing = []
    for text in ctx.env.plan_template:
        for arg in Subgoal.parse(text).args:
            if arg in entities:
                names[arg] = entities[arg]
            elif arg not in ctx.params.get("allow_unbound", ()):
                missing.append(arg)
    if missing:
        raise SkillFailure("grounding_failed", f"the scene has no {sorted(set(missing))}", missing=sorted(set(missing)))
    ctx.write("grounding", names)


@SKILLS.register("update_world_state")
def update_world_state(ctx: SkillContext) -> None:
    """Summarize the grounded entities' observed features; remember what was first seen (for memory tasks)."""
    obs: Observation = ctx.read("observation")
    grounding: dict[str, str] = ctx.read("grounding")
    previous: dict[str, Any] | None = ctx.read("world_state")
    now = {name: _features_of(obs, name) for name in grounding}
    first = dict(previous["first_seen"]) if previous else {}
    for name, feats in now.items():
        if feats and name not in first:
            first[name] = feats
    ctx.write("world_state", {"step": obs.step, "entities": now, "first_seen": first})


def _features_of(obs: Observation, name: str) -> dict[str, np.ndarray]:
    prefix = f"{name}/"
    return {k[len(prefix):]: np.array(v, copy=True) for k, v in obs.features.items() if k.startswith(prefix)}
