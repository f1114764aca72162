"""The dm_control env adapter: :class:`ManipulationEnv` implements ``engine.runtime.components.EnvAdapter``.

One composer environment per adapter, compiled once and reused across resets
(``recompile_mjcf_every_episode=False``); physics is always read through the composer environment, so no
reference outlives a reset. Camera images are rendered on demand in :meth:`ManipulationEnv.observe`
rather than after every control step.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

if not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
from dm_control import composer
from dm_control.rl import control

from engine.errors import InfraFailure
from engine.types import ActionSpec, Observation
from envs import physical, predicates
from envs.builtin import build_builtin
from envs.perturb import perturb
from envs.render import add_cameras, apply_render_quality, observation_settings
from envs.scene import build_scene
from envs.snapshot import Snapshotter
from envs.state import EnvState, get_state, set_state
from envs.task_spec import TaskSpec, task_entities, validate_task
from envs.tasks import load_task
from envs.world import Body, Region, WorldState

logger = logging.getLogger(__name__)
logger.addHandler(logging.NullHandler())

#: Beyond these magnitudes the state counts as diverged even if MuJoCo did not complain.
_MAX_QVEL = 1e4


@dataclass(frozen=True)
class RobotModel:
    """Indices and gains a kinematic planner needs (the compiled model is reused, so these stay valid)."""

    model: Any
    arm_qpos: np.ndarray
    arm_dofs: np.ndarray
    finger_qpos: np.ndarray
    pinch_site: int
    arm_kv: np.ndarray
    arm_damping: np.ndarray
    arm_vmax: np.ndarray
    finger_range: tuple[float, float]
    control_dt: float


class ManipulationEnv:
    """A dm_control manipulation task behind the loop's ``EnvAdapter`` protocol."""

    def __init__(
        self,
        spec: TaskSpec,
        *,
        vision: bool = False,
        image_size: int = 84,
        render_quality: str = "fast",
        seed_offset: int = 0,
        cameras: tuple[str, ...] = ("front_close",),
        prop_features: bool | None = None,
    ) -> None:
        self.spec = spec
        self.task_name = spec.name
        self.instruction = spec.instruction
        self.plan_template = tuple(spec.plan)
        self.max_steps = spec.max_steps
        self.vision, self.image_size, self.cameras = vision, int(image_size), tuple(cameras)
        self.seed_offset = int(seed_offset)
        #: Object and region poses are features; a vision observation (``prop_features`` unset) carries neither.
        self.prop_features = (not vision) if prop_features is None else bool(prop_features)
        settings = observation_settings(self.prop_features)
        if spec.builtin is not None:
            self._binding = build_builtin(spec.builtin, settings)
        else:
            tree = predicates.parse(spec.success, "task.success", task_entities(spec))
            self._binding = build_scene(spec, settings, tree)
        self._visited = [leaf.args for leaf in _leaves(spec) if leaf.op == "visited"]
        add_cameras(self._binding.task.root_entity.mjcf_model, self.cameras)
        apply_render_quality(self._binding.task.root_entity.mjcf_model, render_quality, self.image_size)
        self._env = composer.Environment(
            self._binding.task,
            time_limit=float("inf"),
            recompile_mjcf_every_episode=False,
            strip_singleton_obs_buffer_dim=True,
            random_state=np.random.RandomState(self.seed_offset),
        )
        self._env.reset()  # compiles once; initialize_episode_mjcf hooks run here and never again
        self._snap = Snapshotter(self._env.physics, self._binding.objects, self._binding.task.hand)
        self.action_spec = _action_spec(self._env.action_spec())
        self._robot = self._robot_model()
        self._reach = _reach_solver(self._robot, spec)
        self._steps, self._episode, self._broken = 0, 0, False
        self._readers: list[tuple[str, Any]] = []
        self._initial: dict[str, Body] = {}
        self._latched: set[tuple[str, str, str]] = set()
        #: The colour a region is drawn in (what a camera sees of the pad; a memory cue is matched against it).
        self._region_rgb = {n: np.array(r.rgba[:3], dtype=float) for n, r in spec.scene.regions.items()} if spec.scene else {}

    @property
    def steps(self) -> int:
        """Control steps taken since the last reset."""
        return self._steps

    @property
    def episode(self) -> int:
        """How many resets this adapter has done."""
        return self._episode

    @property
    def physics(self) -> Any:
        """The current physics (read it fresh every time: never keep it across a reset)."""
        return self._env.physics

    def reset(self, seed: int) -> None:
        """Start an episode deterministically from ``seed`` (reusing the compiled model)."""
        self._env.random_state.seed((int(seed) + self.seed_offset) % 2**32)
        self._env.reset()
        self._readers = self._sensor_readers()
        self._steps, self._broken = 0, False
        self._episode += 1
        self._initial = self._snap.bodies(self.physics)
        self._latched = set()
        if self._reach is not None:
            physical.check_reset(self, self._reach)  # what this seed sampled: on the table and reachable

    def state(self) -> EnvState:
        """The episode's state now (physics and counters), for replay and fork."""
        return EnvState(get_state(self.physics), self._steps, [list(k) for k in sorted(self._latched)])

    def state_recorder(self, trace_path: Any) -> Any:
        """An observer saving :meth:`state` beside ``trace_path`` at every chunk boundary."""
        from envs.states_file import StateRecorder

        return StateRecorder(self, trace_path)

    def saved_states(self, trace_path: Any) -> list[tuple[dict[str, Any], EnvState]]:
        """The states a :meth:`state_recorder` saved beside ``trace_path``."""
        from envs.states_file import read_states

        return read_states(trace_path)

    def restore(self, state: EnvState) -> None:
        """Continue the current episode (reset with its seed first) from a saved :meth:`state`."""
        set_state(self.physics, state.physics)
        self._steps, self._broken = int(state.steps), False
        self._latched = {tuple(k) for k in state.latched}  # type: ignore[misc]
        restore = getattr(self._binding.task, "restore", None)
        if restore is not None:
            restore(self.physics, self._steps)
        updater = self._env._observation_updater  # the composer env reads observables from physics here
        updater.update()
        self._obs = updater.get_observation()

    def sensors(self) -> dict[str, str]:
        """Entity name -> the prefix its sensors are keyed by in :meth:`observe` (``brick`` -> ``brick/``).

        dm_control keys a prop's observables by its model name (``duplo2x4/position``); the adapter re-keys
        them by the name the task gives the entity, so a plan's names are the observation's names.
        """
        return {o.name: f"{o.name}/" for o in self._binding.objects}

    def _sensor_readers(self) -> list[tuple[str, Any]]:
        """(key, reader) for every enabled feature observable, re-keyed by entity name, bound to the physics now."""
        rename = {str(o.body.full_identifier): f"{o.name}/" for o in self._binding.objects}
        readers = []
        for key, observable in self._env.task.observables.items():
            if not observable.enabled or key in self.cameras:
                continue
            for old, new in rename.items():
                if key.startswith(old):
                    key = new + key[len(old) :]
                    break
            readers.append((key, observable.observation_callable(self.physics, self._env.random_state)))
        return readers

    def observe(self) -> Observation:
        """The sensors read from the physics *now* (a push between steps shows), plus region poses and images,
        stamped with the env step.

        Region poses (``green_zone/center``, ``green_zone/half``) and the colour a pad is drawn in
        (``green_zone/rgb``) come with the features; regions have no sensors of their own. With ``prop_features`` off (the default for ``vision=True``) the observation holds
        no object or region pose at all: proprioception and camera images only.
        """
        obs = {key: np.array(read(), dtype=float) for key, read in self._readers}
        if self.prop_features:
            for name, region in self._binding.regions(self.physics).items():
                obs[f"{name}/center"] = np.array(region.center, dtype=float)
                obs[f"{name}/half"] = np.array(region.half, dtype=float)
                if name in self._region_rgb:
                    obs[f"{name}/rgb"] = self._region_rgb[name].copy()
        if self.vision:
            for camera in self.cameras:
                obs[camera] = self.physics.render(self.image_size, self.image_size, camera_id=camera)
        return Observation(self._steps, obs)

    def step(self, action: np.ndarray) -> None:
        """Apply one action; a diverged simulation raises ``InfraFailure("physics_diverged")``."""
        if self._broken:
            raise InfraFailure("physics_diverged", "the simulation diverged earlier; reset first", step=self._steps)
        try:
            self._env.step(action)
        except control.PhysicsError as e:
            self._broken = True
            raise InfraFailure("physics_diverged", str(e), step=self._steps, task=self.task_name) from e
        self._steps += 1
        self._check_state()
        self._binding.after_step(self.physics, self._steps)
        if self._visited:
            self._update_latches()

    def _check_state(self) -> None:
        data = self.physics.data
        if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel)) and np.max(np.abs(data.qvel), initial=0.0) < _MAX_QVEL):
            self._broken = True
            raise InfraFailure("physics_diverged", "non-finite or runaway state", step=self._steps, task=self.task_name)

    def _update_latches(self) -> None:
        bodies = self._snap.bodies(self.physics)
        regions, aliases = self._regions(), self._binding.aliases()
        for obj, region in self._visited:
            region = aliases.get(region, region)
            if regions[region].contains(bodies[obj].pos):
                self._latched.add(("visited", obj, region))

    def world(self) -> WorldState:
        """Privileged snapshot for oracle components (poses, hand, fingers, held object, memory)."""
        physics = self.physics
        hand, arm = self._binding.task.hand, self._binding.task.arm
        touch = self._snap.touching(physics)
        pinch = physics.bind(hand.pinch_site)
        return WorldState(
            step=self._steps,
            episode=self._episode,
            task=self.task_name,
            objects=self._snap.bodies(physics),
            regions=self._regions(),
            pinch_pos=np.array(pinch.xpos),
            pinch_rmat=np.array(pinch.xmat).reshape(3, 3),
            arm_qpos=np.array(physics.bind(arm.joints).qpos),
            arm_qvel=np.array(physics.bind(arm.joints).qvel),
            finger_qpos=np.array(physics.bind(hand.joints).qpos),
            finger_qvel=np.array(physics.bind(hand.joints).qvel),
            held=self._snap.held(physics, touch),
            touching={o.name: int(t) for o, t in zip(self._snap.objects, touch)},
            initial=dict(self._initial),
            aliases=dict(self._binding.aliases()),
            latched=frozenset(self._latched),
        )

    def _regions(self) -> dict[str, Region]:
        regions = self._binding.regions(self.physics)
        for name, (obj, half) in self._binding.places.items():
            start = self._initial[obj]
            regions[name] = Region(center=np.array(start.pos), half=np.array(half), kind="place", support=start.bottom)
        return regions

    def entities(self) -> Mapping[str, str]:
        """Named things a plan may refer to, with their kind."""
        return task_entities(self.spec)

    def evaluate(self) -> bool:
        """The task's terminal success, read from physics."""
        return bool(self._binding.success(self.physics, self.world()))

    def perturb(self, kind: str, **params: Any) -> bool:
        """Inject a fault (``drop_held``, ``push``, ``diverge``); returns whether anything changed."""
        return perturb(self, kind, **params)

    def robot_model(self) -> RobotModel:
        """The compiled model and arm indices, for kinematic planning on a scratch ``MjData``."""
        return self._robot

    def _robot_model(self) -> RobotModel:
        physics = self.physics
        arm, hand = self._binding.task.arm, self._binding.task.hand
        arm_joints, arm_act = physics.bind(arm.joints), physics.bind(arm.actuators)
        fingers = physics.bind(hand.joints)
        return RobotModel(
            model=physics.model.ptr,
            arm_qpos=np.array(arm_joints.qposadr),
            arm_dofs=np.array(arm_joints.dofadr),
            finger_qpos=np.array(fingers.qposadr),
            pinch_site=int(physics.bind(hand.pinch_site).element_id),
            arm_kv=np.array(arm_act.gainprm[:, 0]),
            arm_damping=np.array(arm_joints.damping),
            arm_vmax=np.array(self.action_spec.maximum[:6]),
            finger_range=tuple(fingers.range[0]),
            control_dt=float(self._env.control_timestep()),
        )

    def binding_object(self, name: str) -> Any:
        """The :class:`~envs.binding.ObjectRef` called ``name`` (used by fault injection)."""
        return next(o for o in self._binding.objects if o.name == name)

    def close(self) -> None:
        """Release the simulator."""
        self._env.close()


def _reach_solver(robot: RobotModel, spec: TaskSpec) -> Any:
    """IK on this model for the reset checks of authored scenes (built-in tasks place their own props)."""
    if spec.scene is None:
        return None
    from envs.reach import ReachSolver

    return ReachSolver(robot)


def _leaves(spec: TaskSpec) -> list[Any]:
    if spec.success is None:
        return []
    return list(predicates.parse(spec.success, "task.success", task_entities(spec)).leaves())


def _action_spec(spec: Any) -> ActionSpec:
    names = tuple(spec.name.split("\t")) if spec.name else ()
    return ActionSpec(
        shape=tuple(spec.shape),
        minimum=np.array(spec.minimum, dtype=float),
        maximum=np.array(spec.maximum, dtype=float),
        names=names,
        action_type="joint_velocity",
    )


def make_env(
    task: TaskSpec | Mapping[str, Any] | str,
    *,
    vision: bool = False,
    image_size: int = 84,
    render_quality: str = "fast",
    seed_offset: int = 0,
    cameras: tuple[str, ...] = ("front_close",),
    prop_features: bool | None = None,
) -> ManipulationEnv:
    """Build the adapter for ``task``: a :class:`TaskSpec`, a task config mapping, or a name in ``conf/task``.

    ``vision`` adds ``uint8`` images (``image_size`` square) for ``cameras``; ``render_quality="fast"`` turns
    shadows, reflections and multisampling off; ``prop_features=False`` drops prop and region poses from the features (the default when ``vision``).
    """
    if isinstance(task, str):
        spec = load_task(task)
    else:
        spec = validate_task(dict(task) if isinstance(task, Mapping) else task)
    return ManipulationEnv(
        spec,
        vision=vision,
        image_size=image_size,
        render_quality=render_quality,
        seed_offset=seed_offset,
        cameras=cameras,
        prop_features=prop_features,
    )
