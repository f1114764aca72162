"""How close the hand comes to everything else: hand points (:mod:`policies.hand`) against object shapes.

Objects are described by their collision shapes where the snapshot has them (a pedestal's column and
cradle) and by their bounding boxes otherwise. Distances are signed (negative inside) and exact for the
points; the hand's points lie within ``hand.HULL_ERROR`` of its surface, which the clearance subtracts.
Plain numpy.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from envs.world import Shape
from policies import hand

_IDENTITY = np.eye(3)


def obstacles(world, exclude: str | Sequence[str] = ()) -> list[Shape]:
    """Shapes of every object except ``exclude`` (one name or several)."""
    skip = {exclude} if isinstance(exclude, str) else set(exclude)
    shapes: list[Shape] = []
    for name, body in world.objects.items():
        if name in skip:
            continue
        shapes.extend(body.parts or (Shape("box", np.asarray(body.pos), _IDENTITY, np.asarray(body.half)),))
    return shapes


def near(shapes: Sequence[Shape], centre: np.ndarray, reach: float) -> list[Shape]:
    """The shapes that come within ``reach`` of ``centre`` (a coarse bound, to skip far objects)."""
    return [s for s in shapes if float(distance(s, np.asarray(centre, dtype=float)[None])[0]) < reach]


def distance(shape: Shape, points: np.ndarray) -> np.ndarray:
    """Signed distance of each of ``points`` (N, 3) from ``shape``."""
    local = (np.asarray(points) - shape.pos) @ shape.rot
    if shape.kind == "capsule":
        radius, half_length = shape.size
        local[:, 2] -= np.clip(local[:, 2], -half_length, half_length)
        return np.linalg.norm(local, axis=1) - radius
    excess = np.abs(local) - shape.size
    outside = np.linalg.norm(np.maximum(excess, 0.0), axis=1)
    return np.where(np.max(excess, axis=1) > 0.0, outside, np.max(excess, axis=1))


def segment_clearances(groups: Sequence[np.ndarray], shapes: Sequence[Shape]) -> np.ndarray:
    """Per group of points (each (N_i, 3), arena frame), the smallest signed distance to ``shapes``, less
    ``hand.HULL_ERROR`` (one vectorised pass: the grasp search checks many hand poses at once)."""
    if not shapes:
        return np.full(len(groups), np.inf)
    points = np.vstack(groups)
    nearest = np.min([distance(s, points) for s in shapes], axis=0)
    starts = np.cumsum([0] + [len(g) for g in groups[:-1]])
    return np.minimum.reduceat(nearest, starts) - hand.HULL_ERROR


def points_clearance(points: np.ndarray, shapes: Sequence[Shape]) -> float:
    """Smallest signed distance from ``points`` (N, 3, arena frame) to ``shapes`` (inf without shapes)."""
    if not shapes or len(points) == 0:
        return float("inf")
    return float(min(np.min(distance(s, points)) for s in shapes))


def hand_clearance(shapes: Sequence[Shape], pos: np.ndarray, rot: np.ndarray, closures: Sequence[float] | None = None) -> float:
    """Clearance of the hand with the pinch site at ``pos``, ``rot``: the palm and wrist, plus the fingers at
    ``closures`` (one per finger; ``None`` leaves the fingers out)."""
    local = [hand.palm_points()]
    if closures is not None:
        local += [hand.finger_points(k, c) for k, c in enumerate(closures)]
    return points_clearance(np.vstack(local) @ np.asarray(rot).T + pos, shapes) - hand.HULL_ERROR
