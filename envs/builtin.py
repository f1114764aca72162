"""Bindings for the built-in dm_control manipulation tasks (success definitions from notes/dm_control.md).

Each builder constructs the dm_control task with the given observation settings and returns a
:class:`~envs.binding.TaskBinding` naming its objects and reading its success from physics. The tasks'
private attributes are read here and nowhere else.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from dm_control import mjcf
from dm_control.manipulation import bricks, lift, place, reach

from envs.binding import ObjectRef, TaskBinding
from envs.world import Region

#: Success thresholds of the dm_control tasks.
_REACH_RADIUS = 0.05
_PLACE_RADIUS = 0.05
_PLACE_HAND_AWAY = 0.2
_CLICK = 0.001


def _free(name: str, entity: Any, frame: Any, **kwargs: Any) -> ObjectRef:
    return ObjectRef(name=name, body=frame, geoms=tuple(entity.mjcf_model.find_all("geom")), **kwargs)


def _lift_binding(prop_name: str, name: str, settings: Any) -> TaskBinding:
    task = lift._lift(obs_settings=settings, prop_name=prop_name)
    frame = mjcf.get_attachment_frame(task._prop.mjcf_model)
    period = np.pi / 2 if prop_name == "box" else np.pi
    obj = _free(name, task._prop, frame, grasp_period=period)

    def success(physics: Any, world: Any) -> bool:
        del world
        return bool(task._get_height_of_lowest_vertex(physics) >= task._target_height)

    return TaskBinding(task=task, objects=(obj,), success=success)


def _place_binding(cradle: str, target: str, settings: Any) -> TaskBinding:
    task = place._place(obs_settings=settings, cradle_prop_name="duplo" if cradle == "duplo" else "cradle")
    brick = _free("brick", task._prop, task._prop_frame)
    # The whole pedestal (column and cradle) is one fixed object, so the expert steers clear of the column.
    pedestal = ObjectRef(
        name=target,
        body=mjcf.get_attachment_frame(task._pedestal.mjcf_model),
        geoms=tuple(task._pedestal.mjcf_model.find_all("geom")),
        fixed=True,
        round=True,
    )
    site = task._pedestal.target_site

    def success(physics: Any, world: Any) -> bool:
        del world
        goal = physics.bind(site).xpos
        obj = physics.bind(task._prop_frame).xpos
        tcp = physics.bind(task._hand.tool_center_point).xpos
        return bool(np.linalg.norm(obj - goal) <= _PLACE_RADIUS and np.linalg.norm(tcp - goal) >= _PLACE_HAND_AWAY)

    return TaskBinding(task=task, objects=(brick, pedestal), success=success)


def _reach_binding(settings: Any) -> TaskBinding:
    task = reach._reach(obs_settings=settings, use_site=True)
    target = task._target

    def success(physics: Any, world: Any) -> bool:
        del world
        tcp = physics.bind(task._hand.tool_center_point).xpos
        return bool(np.linalg.norm(tcp - physics.bind(target).xpos) <= _REACH_RADIUS)

    def regions(physics: Any) -> dict[str, Region]:
        return {"target": Region(center=np.array(physics.bind(target).xpos), half=np.full(3, 0.03))}

    return TaskBinding(task=task, objects=(), success=success, regions=regions)


def _stack_binding(settings: Any) -> TaskBinding:
    task = bricks._stack(obs_settings=settings, num_bricks=2, moveable_base=False, randomize_order=False)
    base, top = task._bricks
    objects = (_free("red_brick", base, task._brick_frames[0], fixed=True), _free("green_brick", top, task._brick_frames[1]))

    def success(physics: Any, world: Any) -> bool:
        del world
        return bool(bricks._min_stud_to_hole_distance(physics, base, top) <= _CLICK)

    return TaskBinding(task=task, objects=objects, success=success)


#: How each binding kind of ``envs.task_spec.BUILTIN_TASKS`` is built: ``fn(*args, settings)``.
_BINDINGS: dict[str, Callable[..., TaskBinding]] = {
    "reach": _reach_binding,
    "lift": _lift_binding,
    "place": _place_binding,
    "stack": _stack_binding,
}


def build_builtin(name: str, settings: Any) -> TaskBinding:
    """Construct the built-in task ``name`` with observation ``settings``."""
    from envs.task_spec import BUILTIN_TASKS

    task = BUILTIN_TASKS[name]
    return _BINDINGS[task.binding](*task.args, settings)
