"""A user's own skill: register one Python function, declare its contract in YAML (configs/loop/with_settle.yaml).

`settle_check` runs in the verify phase after each chunk's observation: it writes a `motion` artifact
saying how fast the scene's objects still move. The loop variant makes `verify_progress` wait for it,
so the verifier only ever judges a scene that has come to rest (or says so in the trace).

Run it (from the repository root):

    ESK_PLUGINS=my_skills PYTHONPATH=examples/custom_skill \\
        esk run --config-dir examples/custom_skill/configs loop=with_settle task=lift_brick
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from engine.registry import SKILLS
from engine.runtime.skill_context import SkillContext


class SettleParams(BaseModel):
    """The static params YAML may give (``loop.skills.settle_check.params``); a typo is refused at `esk check`."""

    model_config = ConfigDict(extra="forbid")
    threshold: float = Field(0.05, ge=0, description="m/s below which the scene counts as settled")


@SKILLS.register("settle_check", params=SettleParams)
def settle_check(ctx: SkillContext, threshold: float | None = None) -> None:
    """Largest linear speed among the observed objects (``*/linear_velocity`` features)."""
    obs = ctx.read("observation")
    speeds = [float(np.linalg.norm(v)) for k, v in obs.features.items() if k.endswith("linear_velocity")]
    limit = float(threshold if threshold is not None else ctx.params["threshold"])
    fastest = max(speeds, default=0.0)
    ctx.write("motion", {"step": obs.step, "max_speed": round(fastest, 4), "settled": fastest <= limit})
