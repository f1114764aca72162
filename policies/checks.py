"""Per-subgoal completion and failure tests on privileged state, calibrated to the scripted expert.

:func:`is_done` answers "has this subgoal been achieved?", :func:`failure` "did something go wrong that
another chunk of the same subgoal will not fix?". Both the oracle verifier and the expert's task-level
stage inference use them. Plain numpy.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from engine.types import Subgoal
from policies import geometry as geo
from policies.grasping import GAP_PER_CLOSURE, OPEN_GAP, grasp_pose, rotation_error
from policies.tolerances import DEFAULT, Tolerances

#: Failure codes the oracle reports (routes to ``recover``).
OBJECT_DROPPED = "object_dropped"
GRASP_FAILED = "grasp_failed"
MISPLACED = "misplaced"
NO_PROGRESS = "no_progress"
FAILURES = (OBJECT_DROPPED, GRASP_FAILED, MISPLACED, NO_PROGRESS)

#: Default tolerances (m, rad; :class:`policies.tolerances.Tolerances`): the oracle's are config.
XY_TOL, Z_TOL, YAW_TOL, HOVER_YAW_TOL = DEFAULT.xy, DEFAULT.z, DEFAULT.yaw, DEFAULT.hover_yaw
FINE_XY, FINE_Z = DEFAULT.fine_xy, DEFAULT.fine_z
REST_SPEED = DEFAULT.rest_speed
SETTLED_FINGERS = DEFAULT.settled_fingers
OPEN_CLOSURE = 0.4
#: Verbs during which the object must stay in the hand.


def _near_xy(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    return bool(np.linalg.norm(np.asarray(a)[:2] - np.asarray(b)[:2]) <= tol)


def at_hover(world, obj: str, tol: Tolerances = DEFAULT) -> bool:
    """The pinch is at the hover pose over ``obj``: aligned, fingers pre-shaped."""
    pose = grasp_pose(world, obj)
    return (
        pose.feasible
        and _near_xy(world.pinch_pos, pose.hover, tol.xy)
        and abs(world.pinch_pos[2] - pose.hover[2]) <= tol.z
        and rotation_error(world.pinch_rmat, pose.rot) <= tol.hover_yaw
        and bool(np.all(world.finger_qpos <= 0.15 + 1.2 * np.array(pose.closures) + 0.2))
    )


def at_grasp(world, obj: str, tol: Tolerances = DEFAULT) -> bool:
    """The pinch is at the grasp pose of ``obj``."""
    pose = grasp_pose(world, obj)
    return (
        _near_xy(world.pinch_pos, pose.pos, tol.fine_xy)
        and abs(world.pinch_pos[2] - pose.pos[2]) <= tol.fine_z
        and rotation_error(world.pinch_rmat, pose.rot) <= tol.yaw
    )


def grasped(world, obj: str, tol: Tolerances = DEFAULT) -> bool:
    """``obj`` is pinched and the fingers have stopped closing."""
    return world.held == obj and float(np.max(np.abs(world.finger_qvel))) <= tol.settled_fingers


def lifted(world, obj: str, params: geo.Params) -> bool:
    """``obj`` is held at least ``lift_height`` above where it started."""
    start = world.initial.get(obj, world.objects[obj])
    return world.held == obj and world.objects[obj].bottom >= start.bottom + params.lift_height - 0.01


def above(world, obj: str, target: str, params: geo.Params) -> bool:
    """``obj`` is held over ``target`` at carrying height."""
    body = world.objects[obj]
    return (
        world.held == obj
        and _near_xy(body.pos, geo.target_xy(world, target), params.tol.fine_xy)
        and body.bottom >= geo.support_height(world, target) + geo.DROP_GAP + 0.02
    )


def seated(world, obj: str, params: geo.Params) -> bool:
    """``obj`` sits ``press_depth`` below resting on what is under it (clicked onto studs)."""
    body = world.objects[obj]
    bottom = body.pos[2] - body.local_half_z
    return body.level and bottom <= geo.support_below(world, obj) - params.press_depth + 0.0003


def lowered(world, obj: str, target: str, params: geo.Params | None = None) -> bool:
    """``obj`` is held just above its resting height at ``target`` (on its seat, for pressed objects)."""
    body = world.objects[obj]
    goal = geo.place_center(world, obj, target)
    if params is not None and params.press_depth:
        goal = goal - [0.0, 0.0, geo.DROP_GAP - 0.001]
        return world.held == obj and _near_xy(body.pos, goal, 0.002) and abs(body.pos[2] - goal[2]) <= 0.002
    tol = params.tol if params is not None else DEFAULT
    return world.held == obj and _near_xy(body.pos, goal, tol.fine_xy) and abs(body.pos[2] - goal[2]) <= tol.fine_z


def resting(world, obj: str, tol: Tolerances = DEFAULT) -> bool:
    """``obj`` is out of the hand, untouched and still."""
    return world.held != obj and world.touching.get(obj, 0) == 0 and float(np.linalg.norm(world.objects[obj].vel)) <= tol.rest_speed


def let_go(world, obj: str, tol: Tolerances = DEFAULT) -> bool:
    """``obj`` rests on its own and the fingers have opened well past its width."""
    contact = (OPEN_GAP - world.objects[obj].grasp_half) / GAP_PER_CLOSURE
    return resting(world, obj, tol) and world.closure <= min(contact, 1.0) - 0.2


def placed(world, obj: str, target: str) -> bool:
    """``obj`` rests at ``target``: inside a region, or on (or in) another object."""
    name = world.resolve(target)
    body = world.objects[obj]
    if name in world.regions:
        return world.regions[name].contains(body.pos)
    other = world.objects[name]
    over = np.all(np.abs(body.pos[:2] - other.pos[:2]) <= np.maximum(other.half[:2], 0.02))
    return bool(over and other.bottom <= body.bottom <= other.top + 0.012)


def retreated(world, params: geo.Params) -> bool:
    """The hand is open, touches nothing and is up at retreat height."""
    return world.pinch_pos[2] >= retreat_height(world, params) - params.tol.z and not any(world.touching.values())


def retreat_height(world, params: geo.Params) -> float:
    """Where the pinch site goes on retreat: ``retreat_height`` above the tallest object under the hand."""
    tops = [b.top for b in world.objects.values() if _near_xy(b.pos, world.pinch_pos, 0.1)]
    return min(max(tops, default=0.0) + params.retreat_height, 0.5)


def reached(world, target: str) -> bool:
    """The pinch site is within 2 cm of ``target``."""
    place = world.place_of(target)
    centre = place.pos if hasattr(place, "pos") else place.center
    return bool(np.linalg.norm(world.pinch_pos - centre) <= 0.02)


def return_place(world, obj: str) -> str:
    """Name of the remembered start place of ``obj`` (``<obj>_start`` by convention)."""
    return f"{obj}_start"


# Done-checks, one per plan verb: ``done_<verb>(world, subgoal, params, plan, index)`` (policies/verbs.py
# registers each verb with its check).


def done_approach(w, s, p, plan, i) -> bool:
    return at_hover(w, s.object, p.tol)


def done_descend(w, s, p, plan, i) -> bool:
    return at_grasp(w, s.object, p.tol)


def done_grasp(w, s, p, plan, i) -> bool:
    return grasped(w, s.object, p.tol)


def done_lift(w, s, p, plan, i) -> bool:
    return lifted(w, s.object, p)


def done_carry(w, s, p, plan, i) -> bool:
    return above(w, s.object, s.target, p)


def done_lower(w, s, p, plan, i) -> bool:
    return lowered(w, s.object, s.target, p)


def done_press(w, s, p, plan, i) -> bool:
    return seated(w, s.object, p)


def done_release(w, s, p, plan, i) -> bool:
    return let_go(w, s.object, p.tol)


def done_retreat(w, s, p, plan, i) -> bool:
    return retreated(w, p)


def done_reach(w, s, p, plan, i) -> bool:
    return reached(w, s.object)


def done_place(w, s, p, plan, i) -> bool:
    return resting(w, s.object, p.tol) and placed(w, s.object, s.target)


def done_return(w, s, p, plan, i) -> bool:
    return resting(w, s.object, p.tol) and placed(w, s.object, return_place(w, s.object))


def holds(verb: str) -> bool:
    """Whether the object is in the hand throughout a subgoal of ``verb`` (the verb's registration says)."""
    from engine.registry import PLAN_VERBS

    return verb in PLAN_VERBS and bool(PLAN_VERBS.entry(verb).meta["holds"])


def is_done(world, subgoal: Subgoal, params: geo.Params, plan: Sequence[Subgoal] = (), index: int = 0) -> bool:
    """Whether ``subgoal`` is achieved in ``world``."""
    from engine.registry import PLAN_VERBS

    return bool(PLAN_VERBS.entry(subgoal.verb).meta["done"](world, subgoal, params, plan, index))


def failure(world, subgoal: Subgoal, plan: Sequence[Subgoal] = (), index: int = 0, tol: Tolerances = DEFAULT) -> str | None:
    """A failure code when the active subgoal cannot succeed by continuing, else ``None``."""
    obj = subgoal.object
    if holds(subgoal.verb) and world.held != obj:
        return OBJECT_DROPPED
    if (
        subgoal.verb == "grasp"
        and world.held != obj
        and world.closure >= 0.85
        and float(np.max(np.abs(world.finger_qvel))) <= tol.settled_fingers
    ):
        return GRASP_FAILED
    if subgoal.verb == "release" and let_go(world, obj, tol):
        target = geo.subgoal_target(plan, index, obj)
        if target is not None and not placed(world, obj, target):
            return MISPLACED
    return None
