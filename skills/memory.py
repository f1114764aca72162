"""Memory: what the agent keeps from earlier observations, for names the scene has no sensor for.

A memory task names things that no later observation shows: ``cued_zone`` (the zone whose colour a cue
showed for a few steps, then went dark) and ``box_start`` (where the box was when the episode began). The
grounding binds such names with no sensors (kinds ``alias`` and ``place``). :func:`remember` keeps, from the
observations the loop itself captured,

- the cue's colour, the first time the cue sensor shows one, and binds each alias to the region drawn in
  the nearest colour (the pads' colours are in the observation, as a camera would see them);
- a place ``<object>_start`` at the object's first observed position.

:func:`memory_readings` turns that into readings keyed like a region's (``cued_zone/center``,
``cued_zone/half``), which the execute skill adds to the actor's request: the actor sees the remembered
place as it sees any region, and nothing privileged.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

from pydantic import BaseModel, ConfigDict, Field

if TYPE_CHECKING:  # numpy is imported where it is used: validating a loop config must stay light
    import numpy as np

#: Grounding kinds that are remembered rather than sensed.
MEMORY_KINDS = ("alias", "place")


class MemoryParams(BaseModel):
    """What ``update_world_state`` remembers and how."""

    model_config = ConfigDict(extra="forbid")
    cue_key: str = Field("cue/rgb", description="the observation key of the transient colour cue")
    cue_lit: float = Field(0.05, ge=0, description="the cue counts as shown when a colour channel exceeds this")
    place_suffix: str = Field("_start", description="a place `<object><suffix>` is where <object> was first seen")
    place_half: tuple[float, float, float] = Field((0.025, 0.025, 0.03), description="half extents given to a remembered place (m)")


def remember(
    previous: Mapping[str, Any] | None,
    obs: Mapping[str, np.ndarray],
    grounding: Mapping[str, Mapping[str, Any]],
    first_seen: Mapping[str, Mapping[str, np.ndarray]],
    params: Mapping[str, Any],
    step: int,
) -> dict[str, Any]:
    """The memory after observation ``obs`` (at env step ``step``): what ``previous`` held, plus what is new."""
    import numpy as np

    memory: dict[str, Any] = {"cue": None, "cue_step": None, "bound": {}}
    if previous:
        memory.update({k: previous[k] for k in ("cue", "cue_step") if k in previous})
        memory["bound"] = dict(previous.get("bound", {}))
    cue = obs.get(params["cue_key"])
    if memory["cue"] is None and cue is not None and float(np.max(np.asarray(cue))) > params["cue_lit"]:
        memory["cue"], memory["cue_step"] = np.array(cue, dtype=float), int(step)
    for name, entry in grounding.items():
        if entry.get("kind") not in MEMORY_KINDS or name in memory["bound"]:
            continue
        bound = _alias(obs, memory["cue"]) if entry["kind"] == "alias" else _place(name, first_seen, params)
        if bound is not None:
            memory["bound"][name] = bound
    return memory


def _alias(obs: Mapping[str, np.ndarray], cue: np.ndarray | None) -> dict[str, Any] | None:
    """The region drawn in the colour nearest the cue's (none before the cue was seen)."""
    import numpy as np

    if cue is None:
        return None
    regions = [k[: -len("/rgb")] for k in obs if k.endswith("/rgb") and f"{k[: -len('/rgb')]}/center" in obs]
    if not regions:
        return None
    best = min(regions, key=lambda r: float(np.linalg.norm(np.asarray(obs[f"{r}/rgb"]) - cue)))
    return {"is": best, "center": np.array(obs[f"{best}/center"], dtype=float), "half": np.array(obs[f"{best}/half"], dtype=float)}


def _place(name: str, first_seen: Mapping[str, Mapping[str, np.ndarray]], params: Mapping[str, Any]) -> dict[str, Any] | None:
    """``<object>_start`` at the object's first observed position (none if it was never seen)."""
    import numpy as np

    suffix = params["place_suffix"]
    obj = name[: -len(suffix)] if suffix and name.endswith(suffix) else None
    seen = first_seen.get(obj, {}) if obj else {}
    if "position" not in seen:
        return None
    return {"of": obj, "center": np.array(seen["position"], dtype=float), "half": np.array(params["place_half"], dtype=float)}


def memory_readings(memory: Mapping[str, Any] | None, observation: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """Readings for the remembered names, keyed like a region's; names the observation already has are left alone."""
    import numpy as np

    out: dict[str, np.ndarray] = {}
    for name, bound in dict((memory or {}).get("bound", {})).items():
        if f"{name}/center" not in observation:
            out[f"{name}/center"] = np.array(bound["center"], dtype=float)
            out[f"{name}/half"] = np.array(bound["half"], dtype=float)
    return out
