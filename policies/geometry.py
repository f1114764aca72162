"""Where things go: carry and place heights, supports, targets (grasp poses live in :mod:`policies.grasping`).

Shared by the scripted expert (which moves there) and the oracle verifier (which checks that it got
there), so the two agree by construction. Plain numpy over :class:`envs.world.WorldState`.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from policies.tolerances import DEFAULT, Tolerances

T = TypeVar("T")

#: Gap left under an object lowered onto its support before the fingers open (m).
DROP_GAP = 0.006


@dataclass(frozen=True)
class Params:
    """Task-specific heights (from ``TaskSpec.expert``) and the completion checks' tolerances."""

    lift_height: float = 0.10
    carry_clearance: float = 0.05
    retreat_height: float = 0.15
    align_yaw: bool = False
    press_depth: float = 0.0
    tol: Tolerances = DEFAULT


def wrap(angle: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def slerp(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """Rotation matrix ``t`` of the way from ``a`` to ``b`` (about the axis of the rotation between them)."""
    delta = np.asarray(b) @ np.asarray(a).T
    angle = float(np.arccos(np.clip((np.trace(delta) - 1.0) / 2.0, -1.0, 1.0)))
    if angle < 1e-9:
        return np.array(b, dtype=float)
    axis = np.array([delta[2, 1] - delta[1, 2], delta[0, 2] - delta[2, 0], delta[1, 0] - delta[0, 1]])
    norm = float(np.linalg.norm(axis))
    if norm < 1e-9:  # a half turn: any perpendicular axis will do
        return np.array(b, dtype=float) if t >= 0.5 else np.array(a, dtype=float)
    k = _skew(axis / norm)
    turn = np.eye(3) + np.sin(t * angle) * k + (1.0 - np.cos(t * angle)) * k @ k
    return turn @ np.asarray(a)


def upright(quat: np.ndarray, limit: float = np.radians(25.0)) -> np.ndarray:
    """The smallest rotation that turns a body with orientation ``quat`` (w, x, y, z) upright; none when it
    leans by more than ``limit`` (it is not held the usual way: better put down as it is)."""
    w, x, y, z = np.asarray(quat, dtype=float) / max(float(np.linalg.norm(quat)), 1e-12)
    up = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])  # the body's z axis
    axis = np.cross(up, [0.0, 0.0, 1.0])
    sin, cos = float(np.linalg.norm(axis)), float(up[2])
    if sin < 1e-9 or np.arctan2(sin, cos) > limit:
        return np.eye(3)
    k = _skew(axis / sin)
    return np.eye(3) + sin * k + (1.0 - cos) * k @ k


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def support_height(world, target: str) -> float:
    """Height an object placed at ``target`` (object, region, bin, remembered place) rests on."""
    place = world.place_of(target)
    return place.top if hasattr(place, "top") else place.floor


def target_xy(world, target: str) -> np.ndarray:
    """Horizontal centre of ``target``."""
    place = world.place_of(target)
    centre = place.pos if hasattr(place, "pos") else place.center
    return np.array(centre[:2], dtype=float)


def obstacle_top(world, exclude: str | None) -> float:
    """Highest point of anything the carried object must clear (other objects, bin walls; not what the hand
    touches, which moves with it)."""
    tops = [b.top for n, b in world.objects.items() if n != exclude and not world.touching.get(n, 0)]
    return max(tops, default=0.0)


def blocking_top(world, start: np.ndarray, end: np.ndarray, exclude: str | None, margin: float = 0.07) -> float | None:
    """Top of the highest object within ``margin`` of the horizontal segment ``start``-``end``, if any."""
    start, end = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    seg = end - start
    length = float(seg @ seg)
    tops = []
    for name, body in world.objects.items():
        if name == exclude:
            continue
        t = 0.0 if length < 1e-12 else float(np.clip((body.pos[:2] - start) @ seg / length, 0.0, 1.0))
        closest = start + t * seg
        if body.gap(closest) < margin:
            tops.append(body.top)
    return max(tops) if tops else None


def carry_bottom(world, obj: str, params: Params) -> float:
    """Height of the carried object's bottom while moving between places."""
    start = world.initial.get(obj, world.objects[obj])
    return max(obstacle_top(world, obj) + params.carry_clearance, start.bottom + params.lift_height)


def place_center(world, obj: str, target: str) -> np.ndarray:
    """Where the object's centre should be just before the fingers open at ``target``."""
    body = world.objects[obj]
    half_z = body.pos[2] - body.bottom
    xy = target_xy(world, target)
    return np.array([xy[0], xy[1], support_height(world, target) + half_z + DROP_GAP])


def support_below(world, obj: str) -> float:
    """Height of whatever lies under ``obj`` now: another object's top, a region's floor, or the ground."""
    body = world.objects[obj]
    best = 0.0
    for name, other in world.objects.items():
        if name != obj and np.all(np.abs(other.pos[:2] - body.pos[:2]) <= other.half[:2]) and other.top <= body.bottom + 0.01:
            best = max(best, other.top)
    for region in world.regions.values():
        if region.kind == "container" and np.all(np.abs(region.center[:2] - body.pos[:2]) <= region.half[:2]):
            best = max(best, region.floor)
    return best


def pinch_offset(world, obj: str) -> np.ndarray:
    """Held object's centre minus the pinch site (world frame), to turn object goals into hand goals."""
    return world.objects[obj].pos - world.pinch_pos


def subgoal_target(plan, index: int, obj: str | None) -> str | None:
    """The destination of the nearest subgoal at or before ``index`` that moves ``obj`` somewhere."""
    for subgoal in reversed(tuple(plan)[: index + 1]):
        if subgoal.object == obj and subgoal.target is not None:
            return subgoal.target
    return None


def per_snapshot(size: int) -> Callable[[Callable[[Any, str], T]], Callable[[Any, str], T]]:
    """Memoise ``fn(world, obj)`` per world snapshot (by identity; the entry keeps the snapshot alive, so
    an id is never reused while cached) — the expert and the checks ask the same question several times."""

    def decorate(fn: Callable[[Any, str], T]) -> Callable[[Any, str], T]:
        memo: dict[tuple[int, str], tuple[Any, T]] = {}

        @functools.wraps(fn)
        def cached(world: Any, obj: str) -> T:
            hit = memo.get((id(world), obj))
            if hit is not None and hit[0] is world:
                return hit[1]
            value = fn(world, obj)
            if len(memo) >= size:
                memo.pop(next(iter(memo)))
            memo[(id(world), obj)] = (world, value)
            return value

        return cached

    return decorate
