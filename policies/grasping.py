"""Choosing a grasp: closing axis, hand tilt away from tall neighbours, finger pre-shape, hover pose.

The Jaco hand closes along the pinch site's x axis; finger 1 faces fingers 2 and 3 and an object ends up
16 mm off the pinch site along its y axis. Candidate grasps (both closing directions, leans about the
closing axis) are checked with the hand's measured shape (:mod:`policies.hand`) against the neighbours'
shapes (:mod:`policies.clearance`) at the grasp pose, on the way down from the hover and where the fingers
close; near a tall neighbour (the pedestal's 7 cm column) the hand leans away or tightens its pre-shape on
that side. All numbers below were measured on the dm_control Jaco model. Plain numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from policies import clearance, hand
from policies.geometry import per_snapshot, wrap

#: Pinch-site distance behind the grasp point (along the approach axis) while hovering (m).
HOVER = 0.05
#: Fingertip inner half gap when fully open, and how much each unit of closure takes off it (m).
OPEN_GAP, GAP_PER_CLOSURE = 0.054, 0.042
#: Widest object half width the hand pinches (m), and the gap kept beside it while approaching.
MAX_GRASP_HALF, PRESHAPE_MARGIN, TIGHT_MARGIN = 0.036, 0.014, 0.005
#: Where a pinched object ends up along the pinch frame's y (the pinch site sits 16 mm off the fingers'
#: midline), and the least gap (m) kept under the lowest fingertip of a leaning hand.
GRASP_CENTRE_Y, FLOOR_GAP = -0.016, 0.002
#: The most (m) a leaning grasp may raise the pinch to keep its lowest fingertip off the support.
MAX_RAISE = 0.008
#: Leans (rad, about the closing axis) a grasp may take to keep the hand clear of neighbours.
MAX_TILT = np.radians(20.0)
TILTS = np.radians(np.arange(-20.0, 20.1, 5.0))
#: Neighbours farther than this from the object cannot touch the hand grasping it (m).
REACH = 0.4
#: Fingers 2 and 3 leave a 35 mm gap between them: a side narrower than this slips through it.
MIN_SPAN = 0.04
MIN_CLEARANCE, SAFE_CLEARANCE = 0.004, 0.012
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
    #: How far the hand stays from neighbours on the way down and while closing (m; inf: none near).
    clearance: float = float("inf")

    @property
    def closure(self) -> float:
        """Mean pre-shape closure."""
        return float(np.mean(self.closures))


@per_snapshot(16)
def grasp_pose(world, obj: str) -> GraspPose:
    """The best grasp of ``obj`` in ``world``: hand clearance first, then little wrist turn, the short side and
    little lean (memoised per world snapshot: the expert and the checks ask for it several times)."""
    return _best_grasp(world, obj)


def grasp_with_yaw(world, obj: str, yaw: float) -> GraspPose:
    """The best grasp of ``obj`` whose closing axis points along ``yaw`` (one of its grasp axes)."""
    return _best_grasp(world, obj, yaw)


def _best_grasp(world, obj: str, only: float | None = None) -> GraspPose:
    """Score every candidate (closing direction, lean); ``only`` keeps the direction nearest that yaw."""
    body = world.objects[obj]
    shapes = clearance.near(clearance.obstacles(world, obj), body.pos, REACH)
    best, best_score = None, -np.inf
    candidates = _candidates(body, world.pinch_yaw)
    if only is not None:
        candidates = [min(candidates, key=lambda c: abs(wrap(c[0] - only)))]
    for yaw, half in candidates:
        # The hand moves toward the chosen grasp, which favours it more: a stateless hysteresis.
        near = float(np.linalg.norm(body.pos[:2] - GRASP_CENTRE_Y * np.array([np.sin(yaw), -np.cos(yaw)]) - world.pinch_pos[:2]))
        turn = abs(wrap(yaw - world.pinch_yaw))
        for tilt in TILTS if shapes else (0.0,):
            rot = _tilted(yaw, float(tilt))
            pos, raised = _grasp_point(body, rot, half)
            clear, closures = _preshape(shapes, pos, rot, half)
            # A raised hand pinches the object near its top edge, where it slips out: a little is fine.
            score = (
                _score(clear, abs(float(tilt)), half == body.grasp_half, turn)
                - 60 * raised
                - 10 * near
                - (10.0 if raised > MAX_RAISE else 0.0)
            )
            if score > best_score:
                best, best_score = (yaw, half, float(tilt), pos, rot, closures, clear), score
    yaw, half, tilt, pos, rot, closures, clear = best
    return GraspPose(
        pos=pos,
        rot=rot,
        hover=pos - HOVER * rot[:, 2],
        yaw=yaw,
        half=half,
        tilt=abs(tilt),
        closures=closures,
        feasible=best_score > -5.0,
        clearance=float(clear),
    )


def _grasp_point(body, rot: np.ndarray, half: float) -> tuple[np.ndarray, float]:
    """Pinch position for a grasp with rotation ``rot``: the object centred between the fingers, the pinch
    ``GRASP_BELOW_TOP`` under its top, raised as far as a leaning hand's lowest fingertip needs to stay off
    the object's support; and that raise."""
    z = min(max(body.top - GRASP_BELOW_TOP, 0.5 * (body.top + body.bottom)), body.top - 0.006)
    shift = GRASP_CENTRE_Y * rot[:2, 1]
    pos = np.array([body.pos[0] - shift[0], body.pos[1] - shift[1], z])
    closures = (closure_for(half), closure_for(half, TIGHT_MARGIN), (OPEN_GAP - half) / GAP_PER_CLOSURE)
    lowest = min(float(np.min(hand.finger_points(f, c) @ rot[2])) for f in range(3) for c in closures) + z
    raised = max(0.0, body.bottom + FLOOR_GAP - lowest)
    return pos + [0.0, 0.0, raised], raised


def _preshape(shapes, pos: np.ndarray, rot: np.ndarray, half: float) -> tuple[float, tuple[float, float, float]]:
    """Per side (finger 1; fingers 2 and 3), the widest pre-shape whose fingers clear neighbours on the way
    down and where they close; with the palm's clearance, the worst clearance left."""
    wide, tight = closure_for(half), closure_for(half, TIGHT_MARGIN)
    if not shapes:
        return np.inf, (wide, wide, wide)
    hover = pos - HOVER * rot[:, 2]
    contact = float(np.clip((OPEN_GAP - half) / GAP_PER_CLOSURE, 0.0, 1.0))
    palm = hand.palm_points() @ rot.T
    groups = [palm + p for p in (pos, 0.5 * (pos + hover), hover)]
    # Per finger: pre-shaped wide and tight on the way down (grasp and hover poses), closing on contact.
    for finger in range(3):
        for closure, where in ((wide, (pos, hover)), (tight, (pos, hover)), (contact, (pos,))):
            local = hand.finger_points(finger, closure) @ rot.T
            groups.append(np.vstack([local + p for p in where]))
    clear = clearance.segment_clearances(groups, shapes)
    palm_clear, fingers = float(np.min(clear[:3])), clear[3:].reshape(3, 3)
    chosen = []
    for side in ((0,), (1, 2)):
        at_wide = float(min(min(fingers[f, 0], fingers[f, 2]) for f in side))
        at_tight = float(min(min(fingers[f, 1], fingers[f, 2]) for f in side))
        chosen.append((at_wide, wide) if at_wide >= SAFE_CLEARANCE else max((at_wide, wide), (at_tight, tight)))
    (clear_a, closure_a), (clear_b, closure_b) = chosen
    return min(palm_clear, clear_a, clear_b), (closure_a, closure_b, closure_b)


def _score(clear: float, tilt: float, short: bool, turn: float) -> float:
    """Prefer grasps whose hand clears neighbours by ``MIN_CLEARANCE``, then little wrist turn (a radian
    takes the wrist ~1.4 s), then the short side, then little tilt."""
    feasible = clear >= MIN_CLEARANCE and tilt <= MAX_TILT + 1e-9
    tight = 100.0 * max(SAFE_CLEARANCE - clear, 0.0)  # smooth, so a grasp near the limit does not flicker
    return (0.0 if feasible else -10.0) + 10.0 * min(clear, 0.02) - tight - turn + (0.3 if short else 0.0) - 1.5 * tilt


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


def _tilted(yaw: float, tilt: float) -> np.ndarray:
    """Pinch rotation: z down, closing axis at ``yaw``, leaned by ``tilt`` about the closing axis so the
    wrist moves toward the pinch frame's +y (negative ``tilt``: toward -y)."""
    x = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    y0 = np.array([np.sin(yaw), -np.cos(yaw), 0.0])  # the untilted frame's y = z x x
    z0 = np.array([0.0, 0.0, -1.0])
    c, s = np.cos(tilt), np.sin(tilt)
    z = c * z0 - s * y0
    return np.stack([x, np.cross(z, x), z], axis=1)


def leaned(yaw: float, tilt: float, toward: np.ndarray) -> np.ndarray:
    """Pinch rotation with the closing axis at ``yaw``, the wrist leaned by ``tilt`` toward ``toward`` (x, y)."""
    base = _tilted(yaw, 0.0)
    axis = np.cross([0.0, 0.0, 1.0], [toward[0], toward[1], 0.0])
    axis /= max(float(np.linalg.norm(axis)), 1e-9)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    turn = np.eye(3) + np.sin(tilt) * k + (1 - np.cos(tilt)) * k @ k
    return turn @ base


def closure_for(half: float, margin: float = 0.0) -> float:
    """Finger closure leaving ``margin`` (default ``PRESHAPE_MARGIN``) beside a side of half width ``half``."""
    margin = margin or PRESHAPE_MARGIN
    return float(np.clip((OPEN_GAP - half - margin) / GAP_PER_CLOSURE, 0.0, 0.85))


def rotation_error(current: np.ndarray, goal: np.ndarray) -> float:
    """Angle (rad) of the rotation taking ``current`` to ``goal``."""
    cos = (np.trace(goal.T @ current) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))
