"""Choosing a grasp: closing axis, hand tilt away from tall neighbours, finger pre-shape, hover pose.

The Jaco hand closes along the pinch site's x axis; finger 1 faces fingers 2 and 3 and an object ends up
16 mm off the pinch site along its y axis. The palm is a ~5 cm radius body from 4 cm above the pinch site
up; near a tall neighbour (the pedestal's 7 cm column) the hand leans away about its closing axis so the
palm clears it. All numbers below were measured on the dm_control Jaco model. Plain numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from policies.geometry import wrap

#: Pinch-site distance behind the grasp point (along the approach axis) while hovering (m).
HOVER = 0.05
#: Fingertip inner half gap when fully open, and how much each unit of closure takes off it (m).
OPEN_GAP, GAP_PER_CLOSURE = 0.054, 0.042
#: Widest object half width the hand pinches (m), and the gap kept beside it while approaching.
MAX_GRASP_HALF, PRESHAPE_MARGIN, TIGHT_MARGIN = 0.036, 0.014, 0.005
#: Fingertip offsets across the closing axis in the pinch frame (fingers 1, 2, 3), their half thickness,
#: and where a pinched object ends up (the pinch site sits 16 mm off the fingers' midline).
FINGER_Y, FINGER_RADIUS, GRASP_CENTRE_Y = (-0.017, -0.045, 0.016), 0.01, -0.016
#: Palm bands: (height above the pinch site, radius) — what must clear tall neighbours.
PALM_BANDS = ((0.043, 0.038), (0.073, 0.056), (0.13, 0.058))
MAX_TILT, NUDGE_MAX_TILT = np.radians(12.0), np.radians(38.0)
#: Fingers 2 and 3 leave a 35 mm gap between them: a side narrower than this slips through it.
MIN_SPAN = 0.04
MIN_CLEARANCE, SAFE_CLEARANCE = 0.003, 0.012
#: Distance from a tall neighbour a nudged object is dragged to, and the pinch height over an object's top
#: when pressing on it with closed fingers (their tips reach ~5 mm below the pinch site).
NUDGE_GAP, PRESS_DEPTH = 0.085, -0.008
#: Pinch height below the object's top when grasping: the fingertips sweep ~7 mm below the pinch site.
GRASP_BELOW_TOP = 0.012


@dataclass(frozen=True)
class GraspPose:
    """Where the pinch site goes to grasp an object, and how the fingers are shaped on the way."""

    pos: np.ndarray
    rot: np.ndarray
    hover: np.ndarray
    yaw: float
    half: float
    tilt: float
    #: Pre-shape closure of fingers 1, 2, 3: tight on a side that passes close to a neighbour.
    closures: tuple[float, float, float] = (0.5, 0.5, 0.5)
    #: False when no grasp keeps the fingers and palm clear: the object must be nudged away first.
    feasible: bool = True

    @property
    def closure(self) -> float:
        """Mean pre-shape closure."""
        return float(np.mean(self.closures))


def grasp_pose(world, obj: str) -> GraspPose:
    """The best grasp of ``obj`` in ``world``: finger clearance first, then the short side, then a small turn."""
    body = world.objects[obj]
    best, best_score = None, -np.inf
    for yaw, half in _candidates(body, world.pinch_yaw):
        tilt, lean = _tilt(world, obj, yaw)
        # The hand moves toward the chosen grasp, which favours it more: a stateless hysteresis.
        near = float(np.linalg.norm(body.pos[:2] - GRASP_CENTRE_Y * np.array([np.sin(yaw), -np.cos(yaw)])
                                    - world.pinch_pos[:2]))
        tilt = min(tilt, MAX_TILT + 0.1) * lean
        clearance, closures = _preshape(world, obj, yaw, half)
        score = (_score(clearance, abs(tilt), half == body.grasp_half, abs(wrap(yaw - world.pinch_yaw)))
                 - 20 * _drop(tilt) - 10 * near)
        if score > best_score:
            best, best_score = (yaw, half, float(np.clip(tilt, -MAX_TILT, MAX_TILT)), closures), score
    feasible = best_score > -5.0
    yaw, half, tilt, closures = best
    rot = _tilted(yaw, tilt)
    z = min(max(body.top - GRASP_BELOW_TOP, 0.5 * (body.top + body.bottom)), body.top - 0.006) + _drop(tilt)
    shift = GRASP_CENTRE_Y * rot[:2, 1]
    pos = np.array([body.pos[0] - shift[0], body.pos[1] - shift[1], z])
    return GraspPose(pos=pos, rot=rot, hover=pos - HOVER * rot[:, 2], yaw=yaw, half=half, tilt=abs(tilt),
                     closures=closures, feasible=feasible)


def _preshape(world, obj: str, yaw: float, half: float) -> tuple[float, tuple[float, float, float]]:
    """Per side, the widest pre-shape whose fingertips clear neighbours; the worst clearance left."""
    wide, tight = closure_for(half), closure_for(half, TIGHT_MARGIN)
    sides = []
    # The fingers sweep inward from their pre-shape to the object's side: check where they close, too.
    sweep = finger_clearance(world, obj, yaw, half + FINGER_RADIUS, 1.0), finger_clearance(world, obj, yaw, half + FINGER_RADIUS, -1.0)
    for side, closing in zip((1.0, -1.0), sweep):
        clear_wide = min(finger_clearance(world, obj, yaw, finger_reach(wide), side), closing)
        if clear_wide >= SAFE_CLEARANCE:
            sides.append((clear_wide, wide))
        else:
            sides.append((min(finger_clearance(world, obj, yaw, finger_reach(tight), side), closing), tight))
    (clear_a, closure_a), (clear_b, closure_b) = sides
    return min(clear_a, clear_b), (closure_a, closure_b, closure_b)


def _drop(tilt: float) -> float:
    """How far the lowest fingertip sinks below the pinch site when the hand leans by ``tilt``."""
    return max(0.0, max(y * np.sin(tilt) for y in FINGER_Y))


def _score(clearance: float, tilt: float, short: bool, turn: float) -> float:
    """Prefer grasps whose fingers clear neighbours by ``MIN_CLEARANCE``, then little wrist turn (a radian
    takes the wrist ~1.4 s), then the short side, then little tilt."""
    feasible = clearance >= MIN_CLEARANCE and tilt <= MAX_TILT
    tight = 100.0 * max(SAFE_CLEARANCE - clearance, 0.0)  # smooth, so a grasp near the limit does not flicker
    return (0.0 if feasible else -10.0) + 10.0 * min(clearance, 0.02) - tight - turn + (0.3 if short else 0.0) - 0.5 * tilt


def _candidates(body, current: float) -> list[tuple[float, float]]:
    """Closing-axis yaws (both directions) with the half width the fingers close on."""
    if body.grasp_period <= 0:
        return [(current, body.grasp_half)]
    axes = [(body.yaw, body.grasp_half)]
    if body.grasp_period < np.pi - 1e-6:
        axes.append((body.yaw + np.pi / 2, body.grasp_half))
    elif body.long_half <= MAX_GRASP_HALF and 2 * body.grasp_half >= MIN_SPAN:
        axes.append((body.yaw + np.pi / 2, body.long_half))
    return [(wrap(axis + flip), half) for axis, half in axes for flip in (0.0, np.pi)]


def _tilt(world, obj: str, yaw: float) -> tuple[float, float]:
    """Lean (rad) about the closing axis that lets the palm clear tall neighbours, and its sign."""
    body = world.objects[obj]
    y_axis = np.array([np.sin(yaw), -np.cos(yaw)])
    need, sign = 0.0, 1.0
    for name, other in world.objects.items():
        if name == obj:
            continue
        gap = other.gap(body.pos)
        away = body.pos[:2] - other.pos[:2]
        along = float(y_axis @ away) / max(float(np.linalg.norm(away)), 1e-9)
        for height, radius in PALM_BANDS:
            if other.top > body.top + height - 0.03 and gap < radius:
                tan = (radius - gap) / (height * max(abs(along), 0.2))
                if np.arctan(tan) > need:
                    need, sign = float(np.arctan(tan)), 1.0 if along >= 0 else -1.0
    return need, sign


def _tilted(yaw: float, tilt: float) -> np.ndarray:
    """Pinch rotation: z down, closing axis at ``yaw``, leaned by ``tilt`` about the closing axis so the
    wrist moves toward the pinch frame's +y (negative ``tilt``: toward -y)."""
    x = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    y0 = np.array([np.sin(yaw), -np.cos(yaw), 0.0])  # the untilted frame's y = z x x
    z0 = np.array([0.0, 0.0, -1.0])
    c, s = np.cos(tilt), np.sin(tilt)
    z = c * z0 - s * y0
    return np.stack([x, np.cross(z, x), z], axis=1)


@dataclass(frozen=True)
class Nudge:
    """Drag an object away from a tall neighbour with the closed fingertips pressed on its top."""

    start: np.ndarray
    end: np.ndarray
    rot: np.ndarray


def nudge(world, obj: str, turn: float = 0.0) -> Nudge:
    """Where to press on ``obj`` and how far to drag it so that a clean grasp becomes possible; ``turn``
    rotates the (closed, so symmetric enough) hand about the vertical."""
    body = world.objects[obj]
    gap, other = min(((o.gap(body.pos), o) for n, o in world.objects.items() if n != obj), key=lambda item: item[0])
    away = body.pos[:2] - np.clip(body.pos[:2], other.pos[:2] - other.half[:2], other.pos[:2] + other.half[:2])
    if other.radius > 0 or np.linalg.norm(away) < 1e-9:
        away = body.pos[:2] - other.pos[:2]
    away = away / max(float(np.linalg.norm(away)), 1e-9)
    tilt = max((np.arctan((r - gap) / h) for h, r in PALM_BANDS if r > gap and other.top > body.top + h - 0.03),
               default=0.0)
    yaw = wrap(body.yaw + np.round((world.pinch_yaw - body.yaw) / np.pi) * np.pi + turn)
    rot = leaned(yaw, min(float(tilt) + 0.05, NUDGE_MAX_TILT), away)
    start = np.array([body.pos[0], body.pos[1], body.top + PRESS_DEPTH])
    end = start + np.array([*away, 0.0]) * float(np.clip(NUDGE_GAP - gap, 0.01, 0.06))
    return Nudge(start=start, end=end, rot=rot)


def leaned(yaw: float, tilt: float, toward: np.ndarray) -> np.ndarray:
    """Pinch rotation with the closing axis at ``yaw``, the wrist leaned by ``tilt`` toward ``toward`` (x, y)."""
    base = _tilted(yaw, 0.0)
    axis = np.cross([0.0, 0.0, 1.0], [toward[0], toward[1], 0.0])
    axis /= max(float(np.linalg.norm(axis)), 1e-9)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    turn = np.eye(3) + np.sin(tilt) * k + (1 - np.cos(tilt)) * k @ k
    return turn @ base


def finger_reach(closure: float) -> float:
    """Outer reach of the fingertips from the pinch axis at ``closure``."""
    return float(np.interp(closure, (0.0, 0.5, 1.0), (0.098, 0.057, 0.031)))


def finger_clearance(world, obj: str, yaw: float, reach: float, side: float) -> float:
    """Horizontal gap between one side's fingertips (``side`` +1: finger 1, -1: fingers 2 and 3) pinching
    ``obj`` at ``yaw`` and the nearest other object."""
    centre = world.objects[obj].pos[:2]
    c, s = np.cos(yaw), np.sin(yaw)
    rot = np.array([[c, s], [s, -c]])  # columns: the pinch frame's x and y, seen from above
    tips = (FINGER_Y[0],) if side > 0 else FINGER_Y[1:]
    best = np.inf
    for y in tips:
        for dy in (-FINGER_RADIUS, FINGER_RADIUS):
            point = centre + rot @ np.array([side * reach, y + dy - GRASP_CENTRE_Y])
            for name, other in world.objects.items():
                if name != obj:
                    best = min(best, other.gap(point))
    return best


def closure_for(half: float, margin: float = 0.0) -> float:
    """Finger closure leaving ``margin`` (default ``PRESHAPE_MARGIN``) beside a side of half width ``half``."""
    margin = margin or PRESHAPE_MARGIN
    return float(np.clip((OPEN_GAP - half - margin) / GAP_PER_CLOSURE, 0.0, 0.85))


def rotation_error(current: np.ndarray, goal: np.ndarray) -> float:
    """Angle (rad) of the rotation taking ``current`` to ``goal``."""
    cos = (np.trace(goal.T @ current) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))
