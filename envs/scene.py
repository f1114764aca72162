"""Authored tasks built with ``dm_control.composer``: standard arena, Jaco arm and hand, primitive and
Duplo props placed at random, open bins, goal regions drawn as pads, and memory cues.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from dm_control import composer, mjcf
from dm_control.composer import initializers
from dm_control.composer.observation import observable
from dm_control.composer.variation import distributions, rotations
from dm_control.entities import props
from dm_control.manipulation.shared import arenas, cameras, observations, robots, workspaces

from envs.binding import ObjectRef, TaskBinding
from envs.snapshot import local_box
from envs.task_spec import PropSpec, TaskSpec
from envs.world import Region

_TCP_BOX = workspaces.BoundingBox(lower=(-0.1, -0.1, 0.2), upper=(0.1, 0.1, 0.4))
#: Where props wait (far from the workspace) while the others are placed.
_STAGING = np.array([1.5, 1.5, 0.2])
_PAD_HALF_HEIGHT = 0.0008


class Bin(composer.Entity):
    """An open box: a floor and four walls around an inside of half extents ``size[:2]``, ``size[2]`` high."""

    def _build(self, size: tuple[float, ...], wall: float, rgba: tuple[float, ...], name: str) -> None:
        hx, hy, height = size[0], size[1], size[2]
        self._mjcf_root = mjcf.element.RootElement(model=name)
        body = self._mjcf_root.worldbody
        body.add("geom", name="floor", type="box", size=[hx + wall, hy + wall, wall / 2], pos=[0, 0, wall / 2], rgba=rgba)
        for sx, sy, half in ((1, 0, (wall / 2, hy + wall, height / 2)), (0, 1, (hx + wall, wall / 2, height / 2))):
            for sign in (-1, 1):
                pos = [sign * sx * (hx + wall / 2), sign * sy * (hy + wall / 2), height / 2]
                body.add("geom", type="box", size=list(half), pos=pos, rgba=rgba)

    @property
    def mjcf_model(self) -> Any:
        """The bin's MJCF root."""
        return self._mjcf_root


def _make_prop(name: str, spec: PropSpec, settings: Any) -> composer.Entity:
    options = observations.make_options(settings, observations.FREEPROP_OBSERVABLES)
    if spec.shape == "duplo":
        return props.Duplo(color=tuple(spec.rgba[:3]), observable_options=options)
    if spec.shape == "bin":
        return Bin(size=spec.size, wall=spec.wall, rgba=spec.rgba, name=name)
    size = list(spec.size[:2]) if spec.shape == "cylinder" else list(spec.size)
    extra = {"mass": spec.mass} if spec.mass is not None else {}
    return props.Primitive(geom_type=spec.shape, size=size, rgba=list(spec.rgba), name=name, observable_options=options, **extra)


class SceneTask(composer.Task):
    """A composer task assembled from a :class:`~envs.task_spec.TaskSpec` scene."""

    def __init__(self, spec: TaskSpec, settings: Any) -> None:
        self._spec = spec
        self._arena = arenas.Standard()
        self._arm = robots.make_arm(obs_settings=settings)
        self._hand = robots.make_hand(obs_settings=settings)
        self._arm.attach(self._hand)
        self._arena.attach_offset(self._arm, offset=robots.ARM_OFFSET)
        self.control_timestep = 0.04
        self._task_observables = cameras.add_camera_observables(self._arena, settings, cameras.FRONT_CLOSE)
        self._tcp_initializer = initializers.ToolCenterPointInitializer(
            self._hand, self._arm, position=distributions.Uniform(*_TCP_BOX), quaternion=workspaces.DOWN_QUATERNION
        )
        self.props: dict[str, composer.Entity] = {}
        self.frames: dict[str, Any] = {}
        for name, prop_spec in spec.scene.props.items():
            prop = _make_prop(name, prop_spec, settings)
            fixed = prop_spec.shape == "bin"
            self.frames[name] = self._arena.attach(prop) if fixed else self._arena.add_free_entity(prop)
            self.props[name] = prop
            if fixed:
                obs = observable.MJCFFeature("xpos", self.frames[name])
                obs.configure(**settings.prop_pose._asdict())
                self._task_observables[f"{name}/position"] = obs
        self._add_region_pads()
        self._cue_site, self.cue_choice = self._add_cue(settings), 0
        self._placers: list[Any] | None = None

    def _add_region_pads(self) -> None:
        for name, region in self._spec.scene.regions.items():
            pos = (region.center[0], region.center[1], _PAD_HALF_HEIGHT)
            self._arena.mjcf_model.worldbody.add(
                "site",
                name=f"region_{name}",
                type="box",
                pos=pos,
                rgba=list(region.rgba),
                size=(region.half[0], region.half[1], _PAD_HALF_HEIGHT),
            )

    def _add_cue(self, settings: Any) -> Any:
        cue = self._spec.memory.cue if self._spec.memory else None
        if cue is None:
            return None
        site = self._arena.mjcf_model.worldbody.add(
            "site", name="cue", type="sphere", size=[cue.radius], pos=list(cue.pos), rgba=[0, 0, 0, 0]
        )
        obs = observable.Generic(lambda physics: np.array(physics.bind(site).rgba[:3]))
        obs.configure(**settings.prop_pose._asdict())
        self._task_observables["cue/rgb"] = obs
        return site

    @property
    def root_entity(self) -> Any:
        """The arena."""
        return self._arena

    @property
    def arm(self) -> Any:
        """The Jaco arm."""
        return self._arm

    @property
    def hand(self) -> Any:
        """The Jaco hand."""
        return self._hand

    @property
    def task_observables(self) -> Any:
        """Camera and cue observables."""
        return self._task_observables

    def get_reward(self, physics: Any) -> float:
        """Unused: success is read by the adapter's evaluator."""
        del physics
        return 0.0

    def initialize_episode(self, physics: Any, random_state: Any) -> None:
        """Place fixed props, then free props without overlaps, settle, and pick the cue."""
        self._hand.set_grasp(physics, close_factors=random_state.uniform())
        free = [n for n, p in self._spec.scene.props.items() if p.shape != "bin"]
        for i, name in enumerate(free):
            self.props[name].set_pose(physics, position=_STAGING + [0.3 * i, 0, 0], quaternion=[1, 0, 0, 0])
        for name, prop_spec in self._spec.scene.props.items():
            if prop_spec.shape == "bin":
                place = self._spec.scene.place[name]
                physics.bind(self.frames[name]).pos = [random_state.uniform(*place.x), random_state.uniform(*place.y), 0.0]
        for placer in self._make_placers(physics, free):
            placer(physics, random_state)
        self._tcp_initializer(physics, random_state)
        self._show_cue(physics, random_state)

    def _make_placers(self, physics: Any, free: list[str]) -> list[Any]:
        if self._placers is None:
            self._placers = []
            for i, name in enumerate(free):
                place = self._spec.scene.place[name]
                lift = _origin_lift(physics, self.props[name])
                position = distributions.Uniform((place.x[0], place.y[0], lift), (place.x[1], place.y[1], lift))
                quaternion = rotations.QuaternionFromAxisAngle(
                    axis=(0.0, 0.0, 1.0), angle=distributions.Uniform(*place.yaw, single_sample=True)
                )
                self._placers.append(
                    initializers.PropPlacer(
                        props=[self.props[name]],
                        position=position,
                        quaternion=quaternion,
                        settle_physics=i == len(free) - 1,
                        max_attempts_per_prop=100,
                    )
                )
        return self._placers

    def _show_cue(self, physics: Any, random_state: Any) -> None:
        cue = self._spec.memory.cue if self._spec.memory else None
        if cue is None:
            return
        self.cue_choice = int(random_state.randint(len(cue.choices)))
        colour = self._spec.scene.regions[cue.choices[self.cue_choice]].rgba
        physics.bind(self._cue_site).rgba = [*colour[:3], 1.0]

    def after_step(self, physics: Any, step: int) -> None:
        """Hide the cue once its visible steps are over."""
        cue = self._spec.memory.cue if self._spec.memory else None
        if cue is not None and step == cue.visible_steps:
            physics.bind(self._cue_site).rgba = [0.0, 0.0, 0.0, 0.0]

    def restore(self, physics: Any, step: int) -> None:
        """A restored episode at control step ``step``: hide the cue if its visible steps are over."""
        cue = self._spec.memory.cue if self._spec.memory else None
        if cue is not None and step >= cue.visible_steps:
            physics.bind(self._cue_site).rgba = [0.0, 0.0, 0.0, 0.0]

    def regions(self, physics: Any) -> dict[str, Region]:
        """Goal regions and bin insides, in the arena frame."""
        out = {n: Region(center=np.array(r.center), half=np.array(r.half)) for n, r in self._spec.scene.regions.items()}
        for name, prop_spec in self._spec.scene.props.items():
            if prop_spec.shape == "bin":
                base = np.array(physics.bind(self.frames[name]).xpos)
                hx, hy, height = prop_spec.size[:3]
                out[name] = Region(
                    center=base + [0, 0, (height + prop_spec.wall) / 2],
                    half=np.array([hx, hy, (height - prop_spec.wall) / 2 + 0.02]),
                    kind="container",
                    support=float(base[2] + prop_spec.wall),
                )
        return out

    def aliases(self) -> dict[str, str]:
        """This episode's memory aliases (the cue's zone)."""
        cue = self._spec.memory.cue if self._spec.memory else None
        return {cue.alias: cue.choices[self.cue_choice]} if cue is not None else {}


def _origin_lift(physics: Any, prop: composer.Entity) -> float:
    """Height of the prop's frame origin above its lowest collision point, plus a millimetre."""
    frame = mjcf.get_attachment_frame(prop.mjcf_model)
    ids = np.atleast_1d(physics.bind(prop.mjcf_model.find_all("geom")).element_id)
    center, half = local_box(physics, ids, physics.bind(frame).element_id)
    return float(half[2] - center[2]) + 1e-3


def build_scene(spec: TaskSpec, settings: Any, success: Any) -> TaskBinding:
    """Build the composer task for an authored ``spec``; ``success(world)`` is its predicate."""
    task = SceneTask(spec, settings)
    objects = []
    for name, prop_spec in spec.scene.props.items():
        square = prop_spec.shape == "box" and abs(prop_spec.size[0] - prop_spec.size[1]) < 1e-6
        period = 0.0 if prop_spec.shape == "cylinder" else np.pi / 2 if square else np.pi
        short = 1 if prop_spec.shape == "box" and prop_spec.size[1] < prop_spec.size[0] else 0
        objects.append(
            ObjectRef(
                name=name,
                body=task.frames[name],
                fixed=prop_spec.shape == "bin",
                geoms=tuple(task.props[name].mjcf_model.find_all("geom")),
                grasp_period=period,
                short_axis=short,
            )
        )
    memory = spec.memory
    places = {n: (p.object, np.array(p.half)) for n, p in memory.places.items()} if memory else {}
    return TaskBinding(
        task=task,
        objects=tuple(objects),
        success=lambda physics, world: success.evaluate(world),
        regions=task.regions,
        aliases=task.aliases,
        after_step=task.after_step,
        places=places,
    )
