"""What the scripted expert does for each subgoal verb: a :class:`Motion` (pinch-site waypoints and a
finger command) computed from the world snapshot at chunk start. Plain numpy; the expert turns motions
into joint-velocity chunks.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from engine.types import Subgoal
from policies import checks, clearance
from policies import geometry as geo
from policies.grasping import GRASP_CENTRE_Y, closure_for, grasp_pose, leaned
from policies.kinematics import Waypoint
from policies.nudging import UP, away_from_neighbour, nudge

#: Finger velocity targets (positive closes); the servos saturate at about 1.4 rad/s either way.
OPEN, CLOSE = -5.0, 5.0
#: Finger modes: ``GRIP`` holds with finger 1 at full force and fingers 2 and 3 at half force each (equal
#: torques would let the pair push the object past finger 1); ``SQUEEZE`` closes all three fast until the
#: pair should touch, then grips.
GRIP, SQUEEZE = "grip", "squeeze"
#: Pinch-site speeds (m/s): free motion, carrying, the final centimetres, retreating.
FAST, CARRY, SLOW, RETREAT_SPEED = 0.35, 0.3, 0.15, 0.5
#: Steps the hand waits after opening before it rises out of the way, and how far it rises (m): the rest of
#: the chunk, toward the retreat.
RELEASE_DWELL, RELEASE_RISE = 8, 0.10
#: ``press`` aims the closed fingertips this far (m) into the object's top, so the stalled arm pushes hard.
PRESS_INTO = 0.012
#: Sideways shifts (m) tried to lift an object clear of an overhanging neighbour, the rise (m) that goes
#: with the shift, and the gap (m) the lifted object keeps.
LIFT_SHIFTS, LIFT_FIRST, LIFT_CLEARANCE = (0.0, 0.01, 0.02, 0.03, 0.045), 0.008, 0.004
#: Hand poses checked along a straight move, and how high (m) over the top of what is in the way the pinch
#: travels when that move is blocked.
ROUTE_SAMPLES, OVER = 6, 0.04
#: Within this (m) of a press point horizontally (and low) a nudge presses again without rising first.
NUDGE_NEAR = 0.02
#: Within this (m) of the goal horizontally a blocked move lines up with the goal and goes straight down.
ROUTE_OVER_GOAL = 0.04


@dataclass
class Motion:
    """What one chunk does: pinch-site waypoints (empty = hold still) and a finger velocity command."""

    waypoints: list[Waypoint] = field(default_factory=list)
    finger: float | str = 0.0
    speed: float = FAST
    #: When set, drive the fingers toward this closure (0 open … 1 closed; one value or one per finger).
    closure: float | tuple[float, ...] | None = None
    #: Half width the fingers close on (predicts when a squeeze makes contact).
    half: float = 0.02
    #: Finger behaviour once the hand has arrived at the last waypoint (descend, then squeeze), or at
    #: waypoint ``then_after`` when set (drag closed, then open on the way up).
    then: Motion | None = None
    then_after: int | None = None
    #: A nudge (pressing with the closed hand), whose yaw the expert may choose, and how far the hand
    #: keeps from the neighbour doing it (m).
    nudging: bool = False
    clearance: float = float("inf")


def _rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _hold(world) -> Waypoint:
    return Waypoint(np.array(world.pinch_pos), np.array(world.pinch_rmat))


def _held(world, obj: str, centre: np.ndarray, turn: float = 0.0, tol: float = 0.003, level: bool = False) -> Waypoint:
    """Pinch waypoint that puts the held object's centre at ``centre``, the hand turned by ``turn`` about z
    (and, with ``level``, turned so that the object stands upright: a grasp that leaned tilts it)."""
    rz = _rz(turn) @ (geo.upright(world.objects[obj].quat) if level else np.eye(3))
    return Waypoint(np.asarray(centre) - rz @ geo.pinch_offset(world, obj), rz @ world.pinch_rmat, tol)


def approach(world, subgoal: Subgoal, params: geo.Params) -> Motion:
    """Pre-shape the fingers and move to the hover pose over the object, over obstacles in the way."""
    pose = grasp_pose(world, subgoal.object)
    if not pose.feasible:
        return nudge_away(world, subgoal, params)
    waypoints = _route(world, subgoal.object, pose.hover, pose.rot, pose.closures, 0.004)
    return Motion(waypoints, speed=FAST, closure=pose.closures)


def _route(world, obj: str, goal: np.ndarray, rot: np.ndarray, closures, tol: float) -> list[Waypoint]:
    """Waypoints to ``goal``: straight when the hand (at ``rot``, fingers at ``closures``) keeps clear of
    everything but ``obj`` on the way, else up over what is in the way and down onto the goal."""
    start, goal = np.array(world.pinch_pos), np.asarray(goal, dtype=float)
    shapes = clearance.obstacles(world, obj)
    # The wrist turns on the way: check the hand turned part way, as far as it has come.
    path = [(start + t * (goal - start), geo.slerp(world.pinch_rmat, rot, t)) for t in np.linspace(0.0, 1.0, ROUTE_SAMPLES)[1:]]
    if min((clearance.hand_clearance(shapes, p, r, closures) for p, r in path), default=np.inf) >= 0.0:
        return [Waypoint(goal, rot, tol)]
    if np.linalg.norm(goal[:2] - start[:2]) < ROUTE_OVER_GOAL:  # nearly over the goal: line up, then down
        return [Waypoint(np.array([*goal[:2], max(start[2], goal[2])]), rot, 0.005), Waypoint(goal, rot, tol)]
    blocking = geo.blocking_top(world, start[:2], goal[:2], exclude=obj)
    safe = max((blocking if blocking is not None else goal[2]) + OVER, goal[2])
    waypoints = []
    if start[2] < safe - 0.01:
        waypoints.append(Waypoint(np.array([*start[:2], safe]), rot, 0.02))
    waypoints.append(Waypoint(np.array([*goal[:2], safe]), rot, 0.01))
    waypoints.append(Waypoint(goal, rot, tol))
    return waypoints


def nudge_away(world, subgoal: Subgoal, params: geo.Params, turn: float = 0.0) -> Motion:
    """Close the hand, press on the object's top and drag it away from a tall neighbour (no grasp fits),
    then open to the pre-shape on the way up to the hover of the grasp that now fits.

    The closed hand may press with any yaw: :meth:`ScriptedExpert.motion` tries a few ``turn`` values
    (relative to the grasp that follows) and keeps the first that keeps the hand clear of the neighbour.
    """
    plan = nudge(world, subgoal.object, turn)
    up = np.array([0.0, 0.0, UP])
    pressing = world.touching.get(subgoal.object, 0) and world.pinch_pos[2] < plan.start[2] + 0.02
    if pressing:  # keep dragging from where the hand is
        end = np.array([*(world.pinch_pos[:2] + plan.end[:2] - plan.start[:2]), plan.start[2]])
        waypoints = [Waypoint(end, plan.rot, 0.004, speed=SLOW)]
    else:
        end = plan.end
        low = world.pinch_pos[2] < plan.start[2] + UP and np.linalg.norm(world.pinch_pos[:2] - plan.start[:2]) < NUDGE_NEAR
        # Close by and low already (a press that slipped): press again without going up first.
        waypoints = [] if low else _route(world, subgoal.object, plan.start + up, plan.rot, (1.0, 1.0, 1.0), 0.01)
        waypoints += [Waypoint(plan.start, plan.rot, 0.004), Waypoint(end, plan.rot, 0.004, speed=SLOW)]
    dragged = len(waypoints) - 1
    waypoints.append(Waypoint(end + up, plan.rot, 0.01))
    then = None
    if plan.grasp is not None:
        waypoints.append(Waypoint(plan.grasp.hover, plan.grasp.rot, 0.004))
        then = Motion(closure=plan.grasp.closures)
    return Motion(waypoints, speed=FAST, closure=1.0, nudging=True, then=then, then_after=dragged, clearance=plan.clearance)


def descend(world, subgoal: Subgoal, params: geo.Params) -> Motion:
    """Move the pre-shaped hand along its approach axis to the grasp pose (re-approaching if it drifted)."""
    pose = grasp_pose(world, subgoal.object)
    if not pose.feasible:
        return nudge_away(world, subgoal, params)
    lateral = world.pinch_pos - pose.pos
    lateral -= (lateral @ pose.rot[:, 2]) * pose.rot[:, 2]
    if np.linalg.norm(lateral) > 0.02:
        return approach(world, subgoal, params)
    return Motion([Waypoint(pose.pos, pose.rot, 0.003)], speed=SLOW, closure=pose.closures)


def grasp(world, subgoal: Subgoal, params: geo.Params) -> Motion:
    """Close the fingers at the grasp pose (descending first if the hand is not there yet)."""
    obj = subgoal.object
    squeeze = Motion(finger=SQUEEZE, half=grasp_pose(world, obj).half)
    if world.held == obj or world.touching.get(obj, 0) or checks.at_grasp(world, obj):
        return Motion([_hold(world)], SQUEEZE, half=squeeze.half)
    motion = descend(world, subgoal, params)
    if motion.closure is not None and len(motion.waypoints) == 1:  # a plain descent: squeeze on arrival
        motion.then = squeeze
    return motion


def lift(world, subgoal: Subgoal, params: geo.Params) -> Motion:
    """Raise the held object, ``lift_height`` above its start (or to carrying height): straight up, or first
    a little away from a neighbour that overhangs it (a cradle on its column)."""
    obj = subgoal.object
    if world.held != obj:
        return grasp(world, subgoal, params)
    body = world.objects[obj]
    start = world.initial.get(obj, body)
    height = max(start.bottom + params.lift_height + 0.01, geo.carry_bottom(world, obj, params))
    centre = body.pos + [0.0, 0.0, max(height - body.bottom, 0.0)]
    shift = _lift_shift(world, obj, centre[2])
    if not np.any(shift):
        return Motion([_held(world, obj, centre, tol=0.004)], GRIP, CARRY)
    aside = body.pos + shift + [0.0, 0.0, LIFT_FIRST]
    return Motion([_held(world, obj, aside, tol=0.006), _held(world, obj, centre + shift, tol=0.004)], GRIP, CARRY)


def _lift_shift(world, obj: str, top: float) -> np.ndarray:
    """The least sideways shift (away from the nearest neighbour) after which the object rises to centre
    height ``top`` clear of every neighbour."""
    body = world.objects[obj]
    shapes = clearance.near(clearance.obstacles(world, obj), body.pos, 0.2)
    if not shapes:
        return np.zeros(3)
    away = np.array([*away_from_neighbour(world, obj), 0.0])
    corners = np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1])).reshape(3, -1).T * body.half
    best, best_clear = np.zeros(3), -np.inf
    for shift in LIFT_SHIFTS:
        path = [body.pos + away * shift * t + [0.0, 0.0, LIFT_FIRST * t] for t in (0.5, 1.0)]
        path += [body.pos + away * shift + [0.0, 0.0, z] for z in np.linspace(LIFT_FIRST, top - body.pos[2], 5)]
        clear = clearance.points_clearance(np.vstack([corners + p for p in path]), shapes)
        if clear >= LIFT_CLEARANCE:
            return away * shift
        if clear > best_clear:
            best, best_clear = away * shift, clear
    return best


def carry(world, subgoal: Subgoal, params: geo.Params) -> Motion:
    """Move the held object over the target at carrying height (rising first), lined up with it."""
    obj, target = subgoal.object, subgoal.target
    if world.held != obj:
        return grasp(world, subgoal, params)
    body = world.objects[obj]
    bottom = geo.carry_bottom(world, obj, params)
    height = bottom + (body.pos[2] - body.bottom)
    turn = _turn(world, obj, target, params)
    waypoints = []
    if body.bottom < bottom - 0.005:  # rise first (a tall neighbour may be right beside it)
        waypoints.append(_held(world, obj, np.array([*body.pos[:2], height]), tol=0.01))
    waypoints.append(_held(world, obj, np.array([*geo.target_xy(world, target), height]), turn, level=True))
    return Motion(waypoints, GRIP, CARRY)


def _turn(world, obj: str, target: str, params: geo.Params) -> float:
    """Yaw turn that lines the held object up with a target object (when the task asks for it), else zero."""
    name = world.resolve(target)
    held = world.objects[obj]
    if not params.align_yaw or name not in world.objects or held.grasp_period <= 0:
        return 0.0
    turn = geo.wrap(world.objects[name].yaw - held.yaw)
    return float(turn - np.round(turn / held.grasp_period) * held.grasp_period)


def lower(world, subgoal: Subgoal, params: geo.Params) -> Motion:
    """Lower the held object until it hangs just above its resting height at the target."""
    obj, target = subgoal.object, subgoal.target
    if world.held != obj:
        return grasp(world, subgoal, params)
    goal = geo.place_center(world, obj, target)
    if params.press_depth:  # to be pressed in next: set it down on its seat instead of dropping it
        goal = goal - [0.0, 0.0, geo.DROP_GAP - 0.001]
    if np.linalg.norm(world.objects[obj].pos[:2] - goal[:2]) > 0.015:
        return carry(world, subgoal, params)
    return Motion([_held(world, obj, goal, _turn(world, obj, target, params), tol=0.002, level=True)], GRIP, SLOW)


def release(world, subgoal: Subgoal, params: geo.Params) -> Motion:
    """Open the fingers (lowering straight down first if the object still hangs high)."""
    obj = subgoal.object
    if world.held == obj:
        body = world.objects[obj]
        drop = body.bottom - (geo.support_below(world, obj) + geo.DROP_GAP)
        if drop > 0.012:
            rot = np.array(world.pinch_rmat)
            goal = world.pinch_pos - [0.0, 0.0, drop]
            return Motion(
                [Waypoint(goal + [0.0, 0.0, 0.02], rot, 0.01, speed=CARRY), Waypoint(goal, rot, 0.002)],
                GRIP,
                SLOW,
                then=_let_go(world, obj),
            )
    # Let go, then start rising once the fingers are clear (saves the retreat a chunk).
    rise = Waypoint(world.pinch_pos + [0.0, 0.0, RELEASE_RISE], np.array(world.pinch_rmat), 0.01, speed=RETREAT_SPEED)
    return Motion(
        [Waypoint(np.array(world.pinch_pos), np.array(world.pinch_rmat), 0.01, dwell=RELEASE_DWELL), rise],
        speed=SLOW,
        closure=_let_go(world, obj).closure,
    )


def _let_go(world, obj: str) -> Motion:
    """Open only to the pre-shape width: wide enough to let go, narrow enough to stay clear of bin walls."""
    return Motion(closure=(closure_for(world.objects[obj].grasp_half),) * 3)


def press(world, subgoal: Subgoal, params: geo.Params) -> Motion:
    """Push the (released) object down from above with the closed fingertips (seats Duplo studs)."""
    body = world.objects[subgoal.object]
    # Closing axis across the short side: the closed fingertips (within 13 mm of the axis) land on the top.
    yaw = geo.wrap(body.yaw + np.round((world.pinch_yaw - body.yaw) / np.pi) * np.pi)
    rot = leaned(yaw, 0.0, np.array([1.0, 0.0]))
    centre = np.array([*(body.pos[:2] - GRASP_CENTRE_Y * rot[:2, 1]), body.top + 0.005])
    waypoints = [Waypoint(centre - [0.0, 0.0, PRESS_INTO], rot, 0.002, speed=SLOW)]
    if world.closure < 0.9 or world.pinch_pos[2] > centre[2] + 0.03:
        waypoints.insert(0, Waypoint(centre + [0.0, 0.0, 0.025], rot, 0.006, dwell=6))
    return Motion(waypoints, speed=CARRY, closure=1.0)


def retreat(world, subgoal: Subgoal, params: geo.Params) -> Motion:
    """Open the hand and rise to retreat height (the hand's orientation left free: the arm rises faster)."""
    # Aim past the retreat height so the hand is still moving fast when it crosses it.
    goal = np.array([*world.pinch_pos[:2], min(checks.retreat_height(world, params) + 0.06, 0.55)])
    waypoint = Waypoint(goal, None, 0.004)
    if any(world.touching.values()):  # open before rising, so nothing is dragged along
        stay = Waypoint(np.array(world.pinch_pos), np.array(world.pinch_rmat), 0.01, dwell=RELEASE_DWELL)
        return Motion([stay, waypoint], speed=RETREAT_SPEED, closure=0.3)
    return Motion([waypoint], speed=RETREAT_SPEED, closure=0.3)


def reach(world, subgoal: Subgoal, params: geo.Params) -> Motion:
    """Move the pinch site onto a target site or region centre."""
    place = world.place_of(subgoal.object)
    centre = place.pos if hasattr(place, "pos") else place.center
    return Motion([Waypoint(np.array(centre, dtype=float), np.array(world.pinch_rmat), 0.003)], 0.0, FAST)


def place(world, subgoal: Subgoal, params: geo.Params) -> Motion:
    """Composite pick-and-place: the next primitive toward ``subgoal.object`` resting at its target."""
    obj = subgoal.object
    target = checks.return_place(world, obj) if subgoal.verb == "return" else subgoal.target
    primitive = Subgoal(text=f"{subgoal.verb} {obj}", verb=subgoal.verb, args=(obj, target))
    if world.held == obj:
        if checks.lowered(world, obj, target):
            return release(world, primitive, params)
        if checks.above(world, obj, target, params):
            return lower(world, primitive, params)
        return carry(world, primitive, params)
    if checks.resting(world, obj) and checks.placed(world, obj, target):
        return retreat(world, primitive, params)
    if world.touching.get(obj, 0) and world.closure > checks.OPEN_CLOSURE:
        return release(world, primitive, params)
    return grasp(world, primitive, params)
