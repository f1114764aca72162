"""Schema of one task YAML (``conf/task/*.yaml``): a built-in dm_control task or an authored scene.

Plain pydantic, no MuJoCo: ``esk check`` validates tasks without importing the simulator. Values live in
YAML; this module says what they may be and checks that every name a plan, a predicate or a memory entry
uses is defined, with errors that name the key path (``task.success.in_region[1]``).
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from engine.errors import ConfigError, did_you_mean, raise_all
from engine.registry import PLAN_VERBS
from engine.types import Subgoal
from envs import physical, predicates


#: dm_control manipulation tasks this project wraps (feature observations; vision is a make_env option).
class BuiltinTask(BaseModel):
    """A dm_control built-in task: the names a plan may use (with their kind), and how ``envs.builtin``
    binds it (a binding kind and its arguments)."""

    model_config = ConfigDict(frozen=True)
    entities: dict[str, str]
    binding: str
    args: tuple[str, ...] = ()


#: The built-in tasks, listed once: validation, the reference and the env builder all read this table.
BUILTIN_TASKS: dict[str, BuiltinTask] = {
    "reach_site": BuiltinTask(entities={"target": "region"}, binding="reach"),
    "lift_brick": BuiltinTask(entities={"brick": "prop"}, binding="lift", args=("duplo", "brick")),
    "lift_large_box": BuiltinTask(entities={"box": "prop"}, binding="lift", args=("box", "box")),
    "place_brick": BuiltinTask(entities={"brick": "prop", "pedestal": "fixed"}, binding="place", args=("duplo", "pedestal")),
    "place_cradle": BuiltinTask(entities={"brick": "prop", "cradle": "fixed"}, binding="place", args=("cradle", "cradle")),
    "stack_2_bricks": BuiltinTask(entities={"red_brick": "fixed", "green_brick": "prop"}, binding="stack"),
}
BUILTINS = tuple(BUILTIN_TASKS)

#: Verbs the scripted expert and the oracle verifier understand, with what each subgoal asks.

Vec3 = tuple[float, float, float]
Rgba = tuple[float, float, float, float]
Range = tuple[float, float]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class PropSpec(_Strict):
    """A prop: ``size`` is MuJoCo's (box: half extents; cylinder: radius, half height; bin: inner half
    extents x, y and wall height; duplo: ignored)."""

    shape: Literal["box", "cylinder", "duplo", "bin"] = Field(description="what it is (see Prop shapes below)")
    size: tuple[float, ...] = Field(
        (0.02, 0.02, 0.02),
        description="MuJoCo sizes in metres, per shape (box: half extents; cylinder: radius, half height; bin: inner half extents and wall height)",
    )
    rgba: Rgba = Field((0.8, 0.2, 0.2, 1.0), description="colour, each 0..1")
    mass: float | None = Field(default=None, gt=0, description="kg; default: MuJoCo's from density")
    wall: float = Field(default=0.01, gt=0, description="wall thickness of a bin")

    @field_validator("size")
    @classmethod
    def _positive(cls, value: tuple[float, ...]) -> tuple[float, ...]:
        if not value or any(v <= 0 for v in value):
            raise ValueError("sizes must be positive")
        return value


class PlaceSpec(_Strict):
    """Where a prop starts: uniform ranges for x, y (metres, arena frame) and yaw (radians)."""

    x: Range = Field(description="[lo, hi] metres, arena frame (the arm's base is at y = 0.4)")
    y: Range = Field(description="[lo, hi] metres")
    yaw: Range = Field((-math.pi, math.pi), description="[lo, hi] radians")


class RegionSpec(_Strict):
    """A goal region: an axis-aligned box drawn as a translucent pad on the floor."""

    center: Vec3 = Field(description="[x, y, z] metres, arena frame")
    half: Vec3 = Field(description="half extents [x, y, z] metres; an object is in the region when its centre is inside")
    rgba: Rgba = Field((0.1, 0.8, 0.1, 0.35), description="colour of the pad drawn on the floor")


class SceneSpec(_Strict):
    """An authored scene: props, their random placement and goal regions."""

    props: dict[str, PropSpec] = Field(description="the objects, by name (the names plans and predicates use)")
    place: dict[str, PlaceSpec] = Field({}, description="where each prop starts: every prop needs one")
    regions: dict[str, RegionSpec] = Field({}, description="goal regions, by name")


class CueSpec(_Strict):
    """A colored cue shown for the first ``visible_steps`` control steps, then hidden.

    Each episode picks one of ``choices`` (region names); ``alias`` names the picked region in plans and
    predicates, so ``carry box to cued_zone`` means whichever zone the cue showed.
    """

    alias: str = Field(description="the name plans and predicates use for the cued region")
    choices: tuple[str, ...] = Field(min_length=2, description="regions the cue picks from, one per episode")
    visible_steps: int = Field(default=8, ge=1)
    pos: Vec3 = (0.0, -0.25, 0.02)
    radius: float = Field(default=0.025, gt=0)


class PlaceMemorySpec(_Strict):
    """A remembered place: where ``object`` rested at the start of the episode (never drawn)."""

    object: str = Field(description="the prop whose start pose is remembered")
    half: Vec3 = Field((0.025, 0.025, 0.03), description="half extents of the remembered place (m)")


class MemorySpec(_Strict):
    """What a memory task asks the agent to keep: a transient cue and/or start places."""

    cue: CueSpec | None = Field(None, description="a transient colour cue")
    places: dict[str, PlaceMemorySpec] = Field({}, description="remembered start places, by name (`<object>_start` for `return`)")


class ExpertSpec(_Strict):
    """Task-specific numbers for the scripted expert (heights in metres)."""

    lift_height: float = Field(default=0.10, gt=0, description="how high `lift` raises an object (m)")
    carry_clearance: float = Field(default=0.05, gt=0, description="clearance over obstacles while carrying (m)")
    retreat_height: float = Field(default=0.15, gt=0, description="how high `retreat` raises the hand above what is under it (m)")
    #: Turn a carried object to the yaw of the object it goes onto (bricks on bricks, boxes on boxes).
    align_yaw: bool = False
    #: How far (m) ``press`` must push an object below resting on what is under it (Duplo studs click only
    #: under force: 0.0046 seats a brick on another).
    press_depth: float = Field(default=0.0, ge=0)


class TaskSpec(_Strict):
    """One task: what to say, what to plan, and either a built-in dm_control task or an authored scene."""

    name: str = Field(description="the task's name (its file name in conf/task)")
    instruction: str = Field(description="what the agent is told")
    plan: tuple[str, ...] = Field(min_length=1, description="the plan template: subgoals `<verb> <object> [to <target>]` (see Plan verbs)")
    max_steps: int = Field(default=250, ge=1, description="control steps (0.04 s each) before the episode times out")
    builtin: Literal[BUILTINS] | None = Field(None, description="a dm_control task (see Built-in tasks); exclusive with scene")  # type: ignore[valid-type]
    scene: SceneSpec | None = Field(None, description="an authored scene; exclusive with builtin")
    success: dict[str, Any] | None = Field(None, description="the terminal success predicate of a scene (see Success predicates)")
    memory: MemorySpec | None = Field(None, description="what the agent must remember")
    expert: ExpertSpec = Field(ExpertSpec(), description="numbers for the scripted expert")

    @property
    def subgoals(self) -> tuple[Subgoal, ...]:
        """The plan template parsed into subgoals."""
        return tuple(Subgoal.parse(text) for text in self.plan)


def validate_task(cfg: dict[str, Any] | TaskSpec) -> TaskSpec:
    """Validate one task config (the ``task:`` node) and return its :class:`TaskSpec`.

    Raises :class:`~engine.errors.ConfigError` with a ``task.``-rooted key path on any problem — a schema
    error, a plan verb nobody implements, a name (prop, region, place, alias) that is not defined, or a task
    that makes no physical sense (:mod:`envs.physical`) — and :class:`~engine.errors.ConfigErrors` holding
    every one when there are several, so a file with three mistakes is fixed in one go.
    """
    spec, errors = task_problems(cfg)
    raise_all(errors)
    assert spec is not None
    return spec


def task_problems(cfg: dict[str, Any] | TaskSpec) -> tuple[TaskSpec | None, list[ConfigError]]:
    """The spec (None if the schema failed) and every problem found, in file order."""
    if isinstance(cfg, TaskSpec):
        spec = cfg
    else:
        try:
            spec = TaskSpec.model_validate(cfg)
        except ValidationError as e:
            return None, _schema_errors(e)
    errors = _collect(_check_kind, spec)
    if errors:
        return spec, errors
    names = task_entities(spec)
    errors += _collect(_check_plan, spec, names)
    errors += _collect(_check_memory, spec, names)
    if spec.success is not None:
        errors += _collect(predicates.parse, spec.success, "task.success", names)
    errors += physical.problems(spec)
    return spec, errors


def _collect(check: Any, *args: Any) -> list[ConfigError]:
    """Run one check, which either reports a list of problems, raises the first, or passes."""
    try:
        found = check(*args)
    except ConfigError as e:
        return list(getattr(e, "errors", None) or [e])
    return list(found) if isinstance(found, list) else []


def task_entities(spec: TaskSpec) -> dict[str, str]:
    """Every name a plan or predicate may use, with its kind (prop, region, container, place, alias)."""
    if spec.builtin is not None:
        return dict(BUILTIN_TASKS[spec.builtin].entities)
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


def _schema_errors(error: ValidationError) -> list[ConfigError]:
    out: dict[str, ConfigError] = {}
    for err in error.errors():
        loc = [p for p in err["loc"] if not (isinstance(p, str) and ("[" in p or p.startswith("function-")))]
        path = "task" + "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in loc)
        hint = ""
        if err["type"] == "extra_forbidden" and len(loc) == 1:
            hint = did_you_mean(str(loc[-1]), TaskSpec.model_fields)
        elif err["type"] == "finite_number":
            hint = "write a finite number (no nan, no inf)"
        elif err["type"] == "missing":
            hint = "add it to the task file"
        out.setdefault(path, ConfigError(path, err["msg"], value=err.get("input"), hint=hint))
    return list(out.values())


def _check_kind(spec: TaskSpec) -> list[ConfigError]:
    if (spec.builtin is None) == (spec.scene is None):
        raise ConfigError("task", "set exactly one of 'builtin' and 'scene'", hint=f"built-in tasks: {', '.join(BUILTINS)}")
    if spec.scene is not None and spec.success is None:
        raise ConfigError("task.success", "an authored scene needs a success predicate", hint="e.g. success: {in_region: [box, zone]}")
    errors: list[ConfigError] = []
    if spec.scene is not None:
        for name in spec.scene.place:
            errors += _collect(_known, name, spec.scene.props, f"task.scene.place.{name}", "prop")
        for name in spec.scene.props:
            if name not in spec.scene.place:
                errors.append(
                    ConfigError(
                        f"task.scene.place.{name}",
                        f"prop '{name}' has no placement",
                        hint=f"add place: {{{name}: {{x: [lo, hi], y: [lo, hi]}}}}",
                    )
                )
    return errors


def _check_plan(spec: TaskSpec, names: dict[str, str]) -> list[ConfigError]:
    return [e for i, text in enumerate(spec.plan) for e in _collect(_check_subgoal, i, text, names)]


def _check_subgoal(i: int, text: str, names: dict[str, str]) -> None:
    path = f"task.plan[{i}]"
    try:
        subgoal = Subgoal.parse(text)
    except ValueError as e:
        raise ConfigError(path, str(e), value=text) from e
    if subgoal.verb not in PLAN_VERBS:
        raise ConfigError(path, f"unknown verb '{subgoal.verb}'", value=text, hint=_hint(subgoal.verb, list(PLAN_VERBS)))
    for arg in subgoal.args:
        _known(arg, names, path, "name", value=text)
    if subgoal.verb == "return" and names.get(f"{subgoal.object}_start") != "place":
        raise ConfigError(
            path,
            f"'return {subgoal.object}' needs a remembered place '{subgoal.object}_start'",
            value=text,
            hint=f"add memory: {{places: {{{subgoal.object}_start: {{object: {subgoal.object}}}}}}}",
        )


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
        raise ConfigError(path, f"unknown {kind} '{name}'", value=name if value is None else value, hint=_hint(name, choices))


def _hint(name: str, choices: Any) -> str:
    choices = sorted(choices)
    close = did_you_mean(name, choices)
    known = f"known: {', '.join(choices)}"
    return f"{close} {known}" if close else known
