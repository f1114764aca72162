"""Schema of one task YAML (``conf/task/*.yaml``): a built-in dm_control task or an authored scene.

Plain pydantic, no MuJoCo: ``esk check`` validates tasks without importing the simulator. Values live in
YAML; this module says what they may be and checks that every name a plan, a predicate or a memory entry
uses is defined, with errors that name the key path (``task.success.in_region[1]``).
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from engine.errors import ConfigError, did_you_mean
from engine.types import Subgoal
from envs import predicates

#: dm_control manipulation tasks this project wraps (feature observations; vision is a make_env option).
BUILTINS = ("reach_site", "lift_brick", "place_brick", "place_cradle", "lift_large_box", "stack_2_bricks")

#: Verbs the scripted expert and the oracle verifier understand.
VERBS = ("approach", "descend", "grasp", "lift", "carry", "lower", "release", "press", "retreat", "reach",
         "place", "stack", "return")

Vec3 = tuple[float, float, float]
Rgba = tuple[float, float, float, float]
Range = tuple[float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class PropSpec(_Strict):
    """A prop: ``size`` is MuJoCo's (box: half extents; cylinder: radius, half height; bin: inner half
    extents x, y and wall height; duplo: ignored)."""

    shape: Literal["box", "cylinder", "duplo", "bin"]
    size: tuple[float, ...] = (0.02, 0.02, 0.02)
    rgba: Rgba = (0.8, 0.2, 0.2, 1.0)
    mass: float | None = Field(default=None, gt=0)
    wall: float = Field(default=0.01, gt=0, description="wall thickness of a bin")

    @field_validator("size")
    @classmethod
    def _positive(cls, value: tuple[float, ...]) -> tuple[float, ...]:
        if not value or any(v <= 0 for v in value):
            raise ValueError("sizes must be positive")
        return value


class PlaceSpec(_Strict):
    """Where a prop starts: uniform ranges for x, y (metres, arena frame) and yaw (radians)."""

    x: Range
    y: Range
    yaw: Range = (-math.pi, math.pi)


class RegionSpec(_Strict):
    """A goal region: an axis-aligned box drawn as a translucent pad on the floor."""

    center: Vec3
    half: Vec3
    rgba: Rgba = (0.1, 0.8, 0.1, 0.35)


class SceneSpec(_Strict):
    """An authored scene: props, their random placement and goal regions."""

    props: dict[str, PropSpec]
    place: dict[str, PlaceSpec] = {}
    regions: dict[str, RegionSpec] = {}


class CueSpec(_Strict):
    """A colored cue shown for the first ``visible_steps`` control steps, then hidden.

    Each episode picks one of ``choices`` (region names); ``alias`` names the picked region in plans and
    predicates, so ``carry box to cued_zone`` means whichever zone the cue showed.
    """

    alias: str
    choices: tuple[str, ...] = Field(min_length=2)
    visible_steps: int = Field(default=8, ge=1)
    pos: Vec3 = (0.0, -0.25, 0.02)
    radius: float = Field(default=0.025, gt=0)


class PlaceMemorySpec(_Strict):
    """A remembered place: where ``object`` rested at the start of the episode (never drawn)."""

    object: str
    half: Vec3 = (0.025, 0.025, 0.03)


class MemorySpec(_Strict):
    """What a memory task asks the agent to keep: a transient cue and/or start places."""

    cue: CueSpec | None = None
    places: dict[str, PlaceMemorySpec] = {}


class ExpertSpec(_Strict):
    """Task-specific numbers for the scripted expert (heights in metres)."""

    lift_height: float = Field(default=0.10, gt=0)
    carry_clearance: float = Field(default=0.05, gt=0)
    retreat_height: float = Field(default=0.15, gt=0)
    #: Turn a carried object to the yaw of the object it goes onto (bricks on bricks, boxes on boxes).
    align_yaw: bool = False
    #: How far (m) ``press`` must push an object below resting on what is under it (Duplo studs click only
    #: under force: 0.0046 seats a brick on another).
    press_depth: float = Field(default=0.0, ge=0)


class TaskSpec(_Strict):
    """One task: what to say, what to plan, and either a built-in dm_control task or an authored scene."""

    name: str
    instruction: str
    plan: tuple[str, ...] = Field(min_length=1)
    max_steps: int = Field(default=250, ge=1)
    builtin: Literal[BUILTINS] | None = None  # type: ignore[valid-type]
    scene: SceneSpec | None = None
    success: dict[str, Any] | None = None
    memory: MemorySpec | None = None
    expert: ExpertSpec = ExpertSpec()

    @property
    def subgoals(self) -> tuple[Subgoal, ...]:
        """The plan template parsed into subgoals."""
        return tuple(Subgoal.parse(text) for text in self.plan)


def validate_task(cfg: dict[str, Any] | TaskSpec) -> TaskSpec:
    """Validate one task config (the ``task:`` node) and return its :class:`TaskSpec`.

    Raises :class:`~engine.errors.ConfigError` with a ``task.``-rooted key path on any problem: a schema
    error, a plan verb nobody implements, or a name (prop, region, place, alias) that is not defined.
    """
    if isinstance(cfg, TaskSpec):
        spec = cfg
    else:
        try:
            spec = TaskSpec.model_validate(cfg)
        except ValidationError as e:
            raise _schema_error(e) from e
    _check_kind(spec)
    names = task_entities(spec)
    _check_plan(spec, names)
    _check_memory(spec, names)
    if spec.success is not None:
        predicates.parse(spec.success, "task.success", names)
    return spec


def task_entities(spec: TaskSpec) -> dict[str, str]:
    """Every name a plan or predicate may use, with its kind (prop, region, container, place, alias)."""
    if spec.builtin is not None:
        return dict(BUILTIN_ENTITIES[spec.builtin])
    names: dict[str, str] = {}
    for name, prop in spec.scene.props.items():
        names[name] = "container" if prop.shape == "bin" else "prop"
    names.update({name: "region" for name in spec.scene.regions})
    memory = spec.memory or MemorySpec()
    names.update({name: "place" for name in memory.places})
    if memory.cue is not None:
        names[memory.cue.alias] = "alias"
    return names


#: Names each built-in task exposes (the adapter binds them to dm_control entities).
BUILTIN_ENTITIES: dict[str, dict[str, str]] = {
    "reach_site": {"target": "region"},
    "lift_brick": {"brick": "prop"},
    "lift_large_box": {"box": "prop"},
    "place_brick": {"brick": "prop", "pedestal": "fixed"},
    "place_cradle": {"brick": "prop", "cradle": "fixed"},
    "stack_2_bricks": {"red_brick": "fixed", "green_brick": "prop"},
}


def _schema_error(error: ValidationError) -> ConfigError:
    first = error.errors()[0]
    path = "task" + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in first["loc"])
    hint = ""
    if first["type"] == "extra_forbidden":
        parent = TaskSpec
        hint = did_you_mean(str(first["loc"][-1]), parent.model_fields) if len(first["loc"]) == 1 else ""
    return ConfigError(path, first["msg"], value=first.get("input"), hint=hint)


def _check_kind(spec: TaskSpec) -> None:
    if (spec.builtin is None) == (spec.scene is None):
        raise ConfigError("task", "set exactly one of 'builtin' and 'scene'",
                          hint=f"built-in tasks: {', '.join(BUILTINS)}")
    if spec.scene is not None and spec.success is None:
        raise ConfigError("task.success", "an authored scene needs a success predicate",
                          hint="e.g. success: {in_region: [box, zone]}")
    if spec.scene is not None:
        for name in spec.scene.place:
            _known(name, spec.scene.props, f"task.scene.place.{name}", "prop")
        for name, prop in spec.scene.props.items():
            if name not in spec.scene.place:
                raise ConfigError(f"task.scene.place.{name}", f"prop '{name}' has no placement",
                                  hint=f"add place: {{{name}: {{x: [lo, hi], y: [lo, hi]}}}}")


def _check_plan(spec: TaskSpec, names: dict[str, str]) -> None:
    for i, text in enumerate(spec.plan):
        path = f"task.plan[{i}]"
        try:
            subgoal = Subgoal.parse(text)
        except ValueError as e:
            raise ConfigError(path, str(e), value=text) from e
        if subgoal.verb not in VERBS:
            raise ConfigError(path, f"unknown verb '{subgoal.verb}'", value=text,
                              hint=_hint(subgoal.verb, VERBS))
        for arg in subgoal.args:
            _known(arg, names, path, "name", value=text)
        if subgoal.verb == "return" and names.get(f"{subgoal.object}_start") != "place":
            raise ConfigError(path, f"'return {subgoal.object}' needs a remembered place '{subgoal.object}_start'",
                              value=text, hint=f"add memory: {{places: {{{subgoal.object}_start: "
                                               f"{{object: {subgoal.object}}}}}}}")


def _check_memory(spec: TaskSpec, names: dict[str, str]) -> None:
    memory = spec.memory
    if memory is None:
        return
    for name, place in memory.places.items():
        _known(place.object, names, f"task.memory.places.{name}.object", "prop")
    if memory.cue is not None:
        for i, choice in enumerate(memory.cue.choices):
            regions = {n for n, kind in names.items() if kind in ("region", "container")}
            _known(choice, regions, f"task.memory.cue.choices[{i}]", "region")


def _known(name: str, choices: Any, path: str, kind: str, value: Any = None) -> None:
    if name not in choices:
        raise ConfigError(path, f"unknown {kind} '{name}'", value=name if value is None else value,
                          hint=_hint(name, choices))


def _hint(name: str, choices: Any) -> str:
    choices = sorted(choices)
    close = did_you_mean(name, choices)
    known = f"known: {', '.join(choices)}"
    return f"{close} {known}" if close else known
