"""What the adapter needs to know about one composer task, whether built-in or authored.

A :class:`TaskBinding` names the task's objects (MJCF bodies and their geoms), computes its regions and
its terminal success from physics, and offers hooks for per-episode memory (cue, aliases) — so the
adapter itself never special-cases a task.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from envs.world import Region


@dataclass(frozen=True)
class ObjectRef:
    """A named object: its MJCF body (an attachment frame), its geoms, and how to grasp it.

    ``grasp_period`` is the yaw symmetry of the pinch (pi: two faces; pi/2: a square box; 0: any yaw,
    a cylinder); ``short_axis`` is the local axis (0 = x, 1 = y) the fingers close along.
    """

    name: str
    body: Any
    geoms: tuple[Any, ...]
    fixed: bool = False
    grasp_period: float = np.pi
    short_axis: int = 0
    round: bool = False


def _no_regions(physics: Any) -> dict[str, Region]:
    del physics
    return {}


def _no_hook(physics: Any, step: int) -> None:
    del physics, step


@dataclass
class TaskBinding:
    """A composer task plus the adapter-facing view of it.

    ``success(physics, world)`` is the terminal evaluator; ``regions(physics)`` the goal regions now;
    ``aliases()`` this episode's memory aliases; ``after_step(physics, step)`` runs after every control
    step (a cue hides itself there).
    """

    task: Any
    objects: tuple[ObjectRef, ...]
    success: Callable[[Any, Any], bool]
    regions: Callable[[Any], dict[str, Region]] = _no_regions
    aliases: Callable[[], Mapping[str, str]] = dict
    after_step: Callable[[Any, int], None] = _no_hook
    places: Mapping[str, tuple[str, np.ndarray]] = field(default_factory=dict)
