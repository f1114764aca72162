"""Physical sense of a task, checked before a run: a task that cannot be done fails at ``esk check``, not
after every episode has spent its whole time limit.

:func:`problems` (no MuJoCo; ``esk check`` calls it through :func:`envs.task_spec.validate_task`) returns
one :class:`~engine.errors.ConfigError` per problem, each with its key path and fix:

- ranges ordered (``[lo, hi]``) and on the table; region centres on the table;
- sizes of the right length for the shape (box 3, cylinder 2, bin 3), region halves positive;
- every placement corner and every target reachable by the arm with the hand pointing down (the arm's
  reach, tabulated from inverse kinematics on the task model by ``python -m envs.gen_reach``);
- props the plan grasps narrow enough for the open hand.

:func:`check_reset` does the same for the values an episode actually sampled, with the IK itself on the
task's compiled model, and raises ``InfraFailure("task_invalid")`` (an infrastructure failure of the task,
never a Python error inside a policy).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from typing import Any

from engine.errors import ConfigError, InfraFailure
from envs.reach_table import BASE, REACH

#: Half extent (m) of the arena floor the props stand on (dm_control's Standard arena: a 2 m square plane).
TABLE_HALF = 1.0
#: Inner width (m) of the open Jaco hand between the fingertips; a prop wider than this on its narrowest
#: side cannot be pinched (dm_control's own large box, 18 cm, does not fit).
HAND_OPEN_WIDTH = 0.108
#: Sizes each shape takes (``duplo`` ignores its size), and what they mean.
SIZE_DOCS = {
    "box": (3, "half extents x, y, z"),
    "cylinder": (2, "radius, half height"),
    "bin": (3, "inner half extents x, y and wall height; an open box, fixed in place, a target for carry/lower"),
    "duplo": (0, "ignored: a 2x4 Duplo brick"),
}
SIZE_LENGTH = {shape: n for shape, (n, _) in SIZE_DOCS.items() if n}
#: What :func:`problems` and :func:`check_reset` check (the reference page lists these).
CHECK_DOCS = (
    "no number is NaN or infinite (every numeric field)",
    "ranges are ordered `[lo, hi]` and start ranges stay on the table (|x|, |y| ≤ 1 m); region centres are on the table",
    "`size` has the length its shape takes and every size, half extent and tolerance (`within`, `height`) is positive",
    (
        "every corner of every start range (at grasp and hover height) and every region centre (at carrying height) is within the arm's reach, "
        "pointing down (a reach table from inverse kinematics on the task model, `python -m envs.gen_reach`)"
    ),
    "every prop the plan grasps is narrower than the open hand (0.108 m) on one horizontal side",
    "fault `params` match the schema of their fault kind",
    (
        "at reset: every sampled prop position is finite and on the table, and every grasped prop is reachable by inverse kinematics on the task's "
        "own model; otherwise the episode ends as the infrastructure failure `task_invalid`"
    ),
)
#: How high (m) the pinch site hovers above a prop it approaches (grasping.HOVER) and carries above a target.
HOVER = 0.05


#: Verbs whose object the hand must pinch.
def grasp_verbs() -> frozenset[str]:
    """Verbs whose object the hand takes (their registration says so)."""
    from engine.registry import PLAN_VERBS

    return frozenset(n for n in PLAN_VERBS if PLAN_VERBS.entry(n).meta["grasps"])


def problems(spec: Any) -> list[ConfigError]:
    """Every physical problem of a schema-valid :class:`~envs.task_spec.TaskSpec` (empty: it makes sense)."""
    if spec.scene is None:
        return []
    out: list[ConfigError] = []
    scene = spec.scene
    for name, prop in scene.props.items():
        out += _size(name, prop)
    grasped = {s.object for s in spec.subgoals if s.verb in grasp_verbs()}
    for name in sorted(grasped & set(scene.props)):
        out += _fits_hand(name, scene.props[name])
    for name, place in scene.place.items():
        out += _range(f"task.scene.place.{name}", place)
    for name, region in scene.regions.items():
        out += _region(name, region)
    if out:  # reach is meaningless on reversed ranges or bad sizes
        return out
    for name, place in scene.place.items():
        prop = scene.props.get(name)
        if prop is None:
            continue
        z = _grasp_height(prop)
        for x, y in _corners(place.x, place.y):
            if not reachable(x, y, z) or not reachable(x, y, z + HOVER):
                out.append(_unreachable(f"task.scene.place.{name}", f"corner ({x:g}, {y:g}) of the start range of '{name}'", x, y, z))
                break
    carried = max((_grasp_height(p) * 2 for p in scene.props.values() if p.shape != "bin"), default=0.04)
    for name, region in scene.regions.items():
        x, y, z = region.center
        height = max(z, 0.0) + carried + spec.expert.carry_clearance
        if not reachable(x, y, height):
            out.append(_unreachable(f"task.scene.regions.{name}.center", f"region '{name}'", x, y, height))
    return out


#: Narrowest horizontal width (m) of the props of built-in tasks that the open hand cannot span
#: (dm_control's ``lift._BOX_SIZE`` is a half extent of 0.09 m).
BUILTIN_WIDE_PROPS = {"lift_large_box": ("box", 0.18)}


def notes(spec: Any) -> list[str]:
    """Things ``esk check`` flags without refusing the task: a built-in task whose prop the hand cannot span."""
    wide = BUILTIN_WIDE_PROPS.get(spec.builtin or "")
    if wide is None:
        return []
    name, width = wide
    return [
        f"task.builtin: '{name}' of {spec.builtin} is {width:.2f} m across; the open hand spans {HAND_OPEN_WIDTH} m, so a pinch grasp cannot succeed"
    ]


def _size(name: str, prop: Any) -> list[ConfigError]:
    want = SIZE_LENGTH.get(prop.shape)
    if want is None or len(prop.size) == want:
        return []
    meaning = SIZE_DOCS[prop.shape][1].split(";")[0]
    return [
        ConfigError(
            f"task.scene.props.{name}.size",
            f"a {prop.shape} takes {want} sizes ({meaning}), got {len(prop.size)}",
            value=list(prop.size),
            hint=f"e.g. size: {[0.02] * want}",
        )
    ]


def _fits_hand(name: str, prop: Any) -> list[ConfigError]:
    if prop.shape == "box":
        width = 2 * min(prop.size[0], prop.size[1])
    elif prop.shape == "cylinder":
        width = 2 * prop.size[0]
    else:
        return []
    if width <= HAND_OPEN_WIDTH:
        return []
    return [
        ConfigError(
            f"task.scene.props.{name}.size",
            f"'{name}' is {width:.3f} m across its narrowest side; the open hand spans only {HAND_OPEN_WIDTH} m",
            value=list(prop.size),
            hint=f"make it at most {HAND_OPEN_WIDTH / 2:.3f} half-width on one horizontal axis, or drop the grasping subgoals",
        )
    ]


def _range(path: str, place: Any) -> list[ConfigError]:
    out = []
    for axis in ("x", "y", "yaw"):
        lo, hi = getattr(place, axis)
        if lo > hi:
            out.append(ConfigError(f"{path}.{axis}", f"range [{lo:g}, {hi:g}] is reversed", value=[lo, hi], hint=f"write [{hi:g}, {lo:g}]"))
        elif axis != "yaw" and max(abs(lo), abs(hi)) > TABLE_HALF:
            out.append(
                ConfigError(
                    f"{path}.{axis}",
                    f"range [{lo:g}, {hi:g}] leaves the table (|{axis}| ≤ {TABLE_HALF} m)",
                    value=[lo, hi],
                    hint="keep start ranges within the arm's workspace, about ±0.2 m around the origin",
                )
            )
    return out


def _region(name: str, region: Any) -> list[ConfigError]:
    path = f"task.scene.regions.{name}"
    if any(h <= 0 for h in region.half):
        return [ConfigError(f"{path}.half", "half extents must be positive", value=list(region.half), hint="e.g. half: [0.05, 0.05, 0.03]")]
    x, y, _ = region.center
    if max(abs(x), abs(y)) > TABLE_HALF:
        return [
            ConfigError(
                f"{path}.center",
                f"({x:g}, {y:g}) is off the table (|x|, |y| ≤ {TABLE_HALF} m)",
                value=list(region.center),
                hint="move the region next to the arm, within about 0.2 m of the origin",
            )
        ]
    return []


def _unreachable(path: str, what: str, x: float, y: float, z: float) -> ConfigError:
    r = math.hypot(x - BASE[0], y - BASE[1])
    lo, hi = reach_limits(z)
    return ConfigError(
        path,
        f"{what} is out of the arm's reach: {r:.2f} m from its base at ({BASE[0]:g}, {BASE[1]:g}), pinch height {z:.2f} m, reach {lo:.2f}..{hi:.2f} m",
        hint="move it closer to the workspace centre (0, 0)",
    )


def _grasp_height(prop: Any) -> float:
    """Height (m) of the prop's centre when it rests on the floor (where the pinch closes on it)."""
    if prop.shape == "box":
        return float(prop.size[2])
    if prop.shape == "cylinder":
        return float(prop.size[1])
    if prop.shape == "bin":
        return float(prop.size[2])
    return 0.0096  # a Duplo brick


def _corners(xs: tuple[float, float], ys: tuple[float, float]) -> Iterator[tuple[float, float]]:
    for x in xs:
        for y in ys:
            yield x, y


def reach_limits(z: float) -> tuple[float, float]:
    """Nearest and farthest horizontal distance (m) from the arm base reachable at pinch height ``z``."""
    rows = REACH
    if z <= rows[0][0]:
        return rows[0][1], rows[0][2]
    if z >= rows[-1][0]:
        return rows[-1][1], rows[-1][2]
    for (z0, lo0, hi0), (z1, lo1, hi1) in itertools.pairwise(rows):
        if z0 <= z <= z1:
            return max(lo0, lo1), min(hi0, hi1)  # conservative between rows
    return rows[-1][1], rows[-1][2]


def reachable(x: float, y: float, z: float) -> bool:
    """Whether the pinch site can point down at ``(x, y, z)`` (arena frame), by the reach table."""
    lo, hi = reach_limits(z)
    return lo <= math.hypot(x - BASE[0], y - BASE[1]) <= hi


# ---------------------------------------------------------------- at reset, with the IK itself


def check_reset(env: Any, solver: Any) -> None:
    """Check what this episode sampled: every free prop on the table, finite and reachable, every target reachable.

    ``solver`` is an :class:`envs.reach.ReachSolver` on the env's compiled model. Raises
    ``InfraFailure("task_invalid")`` with the object, its position and the IK residual as evidence.
    """
    from envs.reach import TOLERANCE

    world = env.world()
    for name, body in world.objects.items():
        pos = [float(v) for v in body.pos]
        if not all(math.isfinite(v) for v in pos):
            raise InfraFailure("task_invalid", f"'{name}' was placed at a non-finite position {pos}", object=name, pos=pos)
        if max(abs(pos[0]), abs(pos[1])) > TABLE_HALF or pos[2] < -0.05:
            raise InfraFailure("task_invalid", f"'{name}' starts off the table at {_fmt(pos)}", object=name, pos=pos)
    for name in _grasped(env):
        body = world.objects.get(name)
        if body is None:
            continue
        error = solver.error(body.pos, start=world.arm_qpos)
        if error > TOLERANCE:
            raise InfraFailure(
                "task_invalid",
                f"'{name}' starts out of the arm's reach at {_fmt(body.pos)} (IK residual {error:.3f} m)",
                object=name,
                pos=[float(v) for v in body.pos],
                residual=round(error, 4),
            )


def _grasped(env: Any) -> list[str]:
    return sorted({s.object for s in env.spec.subgoals if s.verb in grasp_verbs() and s.object})


def _fmt(pos: Any) -> str:
    return "(" + ", ".join(f"{float(v):.3f}" for v in pos) + ")"
