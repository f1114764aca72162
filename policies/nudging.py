"""Dragging an object clear of a tall neighbour when no grasp fits: the closed hand presses on its top.

The drag runs away from the nearest neighbour, as far as the shortest shift after which a clean grasp fits
(judged by :func:`policies.grasping.grasp_with_yaw` on the world with the object moved, for each closing
direction, weighing the drag against the wrist turn to that grasp), plus a little for slip. The hand
presses with the closing axis of that grasp, so nothing is left to turn after the drag. The press keeps the
closed hand clear of the neighbour (checked with the hand's shape, as grasps are) on the way down, along
the drag and on the way up; it leans away from the neighbour only as much as that needs. Plain numpy.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from policies import clearance
from policies.geometry import per_snapshot, wrap
from policies.grasping import MIN_CLEARANCE, REACH, SAFE_CLEARANCE, GraspPose, closure_for, grasp_with_yaw, leaned

#: Pinch height over the object's top when pressing (the closed fingertips reach ~6 mm below the pinch),
#: and how far the closed fingertips' contact patch sits along the pinch frame's -y (centred on the object).
PRESS_DEPTH, PRESS_CENTRE = -0.008, 0.010
#: Drag lengths tried (m), and what is added for the object slipping under the fingertips.
DRAGS = tuple(np.arange(0.01, 0.0601, 0.005))
SLIP = 0.006
#: Leans (rad) of the pressing hand away from the neighbour, and offsets (m) of the press point along the
#: drag (the fingertips still land on the top), tried from the least.
LEANS = tuple(np.radians([0.0, 8.0, 16.0, 24.0, 32.0, 38.0]))
OFFSETS = (0.0, 0.006, 0.012)
#: Height (m) above the press point the hand comes down from and rises to.
UP = 0.03
#: Speeds (m/s, rad/s) that weigh a longer drag against the wrist turn to the grasp after it.
DRAG_SPEED, WRIST_SPEED = 0.2, 0.8
#: Finger closures of the pressing hand.
CLOSED = (1.0, 1.0, 1.0)


@dataclass(frozen=True)
class Nudge:
    """Press at ``start``, drag to ``end`` with the closed hand at ``rot``; ``grasp`` is the grasp expected
    once the object has moved (``None`` when no drag makes one fit)."""

    start: np.ndarray
    end: np.ndarray
    rot: np.ndarray
    grasp: GraspPose | None
    clearance: float


def nudge(world, obj: str, turn: float = 0.0) -> Nudge:
    """How to drag ``obj`` clear; the pressing hand's closing axis is that of the grasp that follows (so no
    turn is left after the drag), turned by ``turn``."""
    body = world.objects[obj]
    away = away_from_neighbour(world, obj)
    drag, after = planned_drag(world, obj)
    yaw = wrap((after.yaw if after is not None else press_yaw(world, obj)) + turn)
    shapes = clearance.near(clearance.obstacles(world, obj), body.pos, REACH)
    best = None
    up = np.array([0.0, 0.0, UP])
    for lean in LEANS:
        for offset in OFFSETS:
            rot = leaned(yaw, lean, away)
            start = np.array([*(body.pos[:2] + offset * away + PRESS_CENTRE * rot[:2, 1]), body.top + PRESS_DEPTH])
            end = start + np.array([*away, 0.0]) * drag
            clear = min(clearance.hand_clearance(shapes, p, rot, CLOSED) for p in (start + up, start, end, end + up))
            if best is None or clear > best.clearance + 1e-9:
                best = Nudge(start=start, end=end, rot=rot, grasp=after, clearance=clear)
            if clear >= MIN_CLEARANCE:
                return best
    return best


def press_yaw(world, obj: str) -> float:
    """The object's grasp axis (either way along it) nearest the hand's closing axis."""
    body = world.objects[obj]
    period = body.grasp_period if body.grasp_period > 0 else 2 * np.pi
    return wrap(body.yaw + np.round(wrap(world.pinch_yaw - body.yaw) / period) * period)


def away_from_neighbour(world, obj: str) -> np.ndarray:
    """Horizontal unit vector from the nearest neighbour's footprint toward ``obj``."""
    body = world.objects[obj]
    _, other = min(((o.gap(body.pos), o) for n, o in world.objects.items() if n != obj), key=lambda item: item[0])
    away = body.pos[:2] - np.clip(body.pos[:2], other.pos[:2] - other.half[:2], other.pos[:2] + other.half[:2])
    if other.radius > 0 or np.linalg.norm(away) < 1e-9:
        away = body.pos[:2] - other.pos[:2]
    return away / max(float(np.linalg.norm(away)), 1e-9)


@per_snapshot(8)
def planned_drag(world, obj: str) -> tuple[float, GraspPose | None]:
    """The drag length that makes a clean grasp fit, and that grasp (memoised per world snapshot)."""
    return _drag(world, obj)


def _drag(world, obj: str) -> tuple[float, GraspPose | None]:
    """The drag after which a grasp fits soonest: drag time plus the wrist turn to that grasp, clean grasps
    (``SAFE_CLEARANCE``) before tight ones; each closing direction is weighed on its own, so the choice
    does not flip as the hand turns toward it."""
    body = world.objects[obj]
    away = np.array([*away_from_neighbour(world, obj), 0.0])
    period = body.grasp_period if body.grasp_period > 0 else 2 * np.pi
    yaws = [wrap(body.yaw + k * period) for k in range(round(2 * np.pi / period))] if body.grasp_period > 0 else [world.pinch_yaw]
    best, best_cost = (DRAGS[-1], None), np.inf
    for yaw in yaws:
        turn = abs(wrap(yaw - world.pinch_yaw)) / WRIST_SPEED
        for drag in DRAGS:
            if drag / DRAG_SPEED + turn >= best_cost:
                break
            pose = grasp_with_yaw(moved(world, obj, away * drag), obj, yaw)
            if not pose.feasible:
                continue
            # Clean: clear by SAFE_CLEARANCE with the fingers pre-shaped wide (a tight pre-shape lands on the
            # object's edge when the drag leaves it a little off).
            clean = pose.clearance >= SAFE_CLEARANCE and max(pose.closures) <= closure_for(pose.half) + 1e-9
            cost = drag / DRAG_SPEED + turn + (0.0 if clean else 10.0)
            if cost < best_cost:
                best, best_cost = (drag + SLIP, pose), cost
            if clean:
                break
    return best


def moved(world, obj: str, delta: np.ndarray):
    """``world`` with ``obj`` shifted by ``delta`` (what the grasp would look like after a drag)."""
    body = world.objects[obj]
    objects = dict(world.objects)
    objects[obj] = replace(body, pos=np.asarray(body.pos) + delta)
    return replace(world, objects=objects)
