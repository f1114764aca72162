"""The plan verbs, each registered once: what it means, whether the object is held throughout, whether the
hand takes it, whether the hand travels to a target, the scripted expert's behaviour and the oracle's
done-check. The task validator, the physical checks, the task-format reference, the expert, the oracle and
the progress measure all ask :data:`engine.registry.PLAN_VERBS`.

Behaviours plan with MuJoCo and done-checks read physics, so both are bound lazily: registering (and
validating a task) imports neither.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from engine.registry import PLAN_VERBS


def _lazy(module: str, name: str) -> Callable[..., Any]:
    def call(*args: Any, **kwargs: Any) -> Any:
        return getattr(importlib.import_module(module), name)(*args, **kwargs)

    call.__name__ = call.__qualname__ = name
    return call


def verb(
    name: str,
    doc: str,
    *,
    behaviour: str | None = None,
    done: str | None = None,
    holds: bool = False,
    grasps: bool = False,
    moves: bool = False,
) -> None:
    """Register plan verb ``name`` (behaviour ``policies.behaviours.<behaviour>``, check ``policies.checks.done_<done>``)."""
    meta = {"doc": doc, "holds": holds, "grasps": grasps, "moves": moves, "done": _lazy("policies.checks", f"done_{done or name}")}
    PLAN_VERBS.register(name, **meta)(_lazy("policies.behaviours", behaviour or name))


verb("approach", "`approach X`: hover the open hand over X, aligned with its grasp axis", grasps=True, moves=True)
verb("descend", "`descend X`: lower the open hand around X to the grasp pose", grasps=True, moves=True)
verb("grasp", "`grasp X`: close the fingers on X until it is held", grasps=True)
verb("lift", "`lift X`: raise the held X by `expert.lift_height`", holds=True, grasps=True, moves=True)
verb(
    "carry",
    "`carry X to T`: move the held X over T (a region, bin, place or object) at carrying height",
    holds=True,
    grasps=True,
    moves=True,
)
verb("lower", "`lower X to T`: lower the held X onto T until it rests just above its seat", holds=True, grasps=True, moves=True)
verb("release", "`release X`: open the hand until X rests on its own")
verb("press", "`press X`: push X down by `expert.press_depth` (Duplo studs click only under force)", moves=True)
verb("retreat", "`retreat`: raise the open hand clear of everything", moves=True)
verb("reach", "`reach T`: bring the pinch site within 2 cm of T", moves=True)
verb("place", "`place X to T`: the whole pick-and-place (done when X rests at T)", grasps=True, moves=True)
verb("stack", "`stack X to T`: like place, onto another object", behaviour="place", done="place", grasps=True, moves=True)
verb("return", "`return X`: put X back where it started (needs `memory.places.X_start`)", behaviour="place", grasps=True, moves=True)
