"""The application config: validated once, right after Hydra composes, into typed specs.

``validate_config(dict)`` checks the whole composed config with pydantic (``extra="forbid"``), compiles the
loop, and validates each component's parameters with the model its registry entry declares — all without
importing torch or MuJoCo. Every problem is a :class:`~engine.errors.ConfigError` with a key path.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, Field, PositiveInt, ValidationError

from engine.app.fault_params import fault_param_errors
from engine.compile.compiled import CompiledLoop
from engine.compile.compiler import compile_loop
from engine.errors import ConfigError, did_you_mean, raise_all
from engine.registry import ACTORS, ENVS, PLANNERS, SCHEDULERS, VERIFIERS, Registry
from engine.runtime.faults import FaultSpec
from engine.spec.loop import LoopSpec, Strict

M = TypeVar("M", bound=BaseModel)


class ComponentConfig(BaseModel):
    """``{name: <registered name>, ...params}``; the params are validated by the registered model."""

    model_config = ConfigDict(extra="allow", frozen=True)
    name: str

    def params(self) -> dict[str, Any]:
        """Everything but the name."""
        return dict(self.model_extra or {})


#: The most episodes one run dir holds (``run.episodes=1e9`` is a typo, not a plan).
MAX_EPISODES = 1_000_000


class TraceSpec(Strict):
    """What traces record."""

    enabled: bool = True
    values: bool = Field(True, description="store artifact values (observations, chunks), not only summaries")
    inline_max: int = Field(4, ge=0, description="arrays with more elements go to the binary sidecar <trace>.arrays")


class RunSpec(Strict):
    """How ``esk run`` runs."""

    episodes: PositiveInt = Field(1, le=MAX_EPISODES, description=f"at most {MAX_EPISODES:,} per run dir (sweep seeds for more)")
    progress: bool | None = Field(None, description="rich progress display; default: when stdout is a terminal")
    resume: bool = Field(True, description="skip episodes a previous run in the same dir completed")
    strict: bool = Field(
        False, description="re-raise a skill's exception that its contract does not map (bugs fail loudly; on in the test suite)"
    )
    trace: TraceSpec = TraceSpec()


class GraphFormat(str, Enum):
    """Export formats of ``esk graph``."""

    mermaid = "mermaid"
    dot = "dot"
    svg = "svg"
    png = "png"
    json = "json"


class GraphSpec(Strict):
    """What ``esk graph`` draws."""

    format: GraphFormat = GraphFormat.mermaid
    out: str | None = Field(None, description="output file; default: print mermaid/dot/json, or graph.<format>")
    overlay: str | None = Field(None, description="a run or sweep dir whose traces give visit/block counts")
    plan: bool = Field(False, description="draw the task's plan (its subgoals and the phases each passes through) beside the machine")


class ReportSpec(Strict):
    """What ``esk report DIR`` writes."""

    dir: str | list[str] | None = Field(
        None, description="the run or sweep dir to aggregate (the positional DIR), or several, side by side (esk report A B)"
    )
    out: str | None = Field(None, description="where to write; default DIR/report (several dirs: report/ in the dir holding them)")
    pages: int = Field(20, ge=0, description="episode viewer pages to write (0: none)")
    plots: bool = True

    def dirs(self) -> list[str]:
        """The dirs given, as a list (empty: none)."""
        return [] if self.dir is None else [self.dir] if isinstance(self.dir, str) else list(self.dir)


class AppConfig(Strict):
    """The composed config of every verb."""

    loop: LoopSpec
    task: dict[str, Any]
    env: ComponentConfig
    scheduler: ComponentConfig
    actor: ComponentConfig | None = None
    verifier: ComponentConfig | None = None
    planner: ComponentConfig | None = None
    faults: list[FaultSpec] = Field(default_factory=list)
    run: RunSpec = RunSpec()
    graph: GraphSpec = GraphSpec()
    seed: int = 0
    ablation: dict[str, Any] = Field({}, description="which ablation this config is (set by conf/ablation)")
    calibration: dict[str, Any] = Field({}, description="which calibrated loop settings this config runs in (set by conf/calibration)")
    experiment: dict[str, Any] = Field({}, description="free-form experiment metadata")
    report: ReportSpec = ReportSpec()
    fork: str | None = Field(None, description="TRACE@STEP: start every episode from the state that trace saved at env step STEP")
    serve: dict[str, Any] = Field({}, description="settings of `esk serve` (validated by the package that serves)")
    collect: dict[str, Any] = Field({}, description="settings of `esk collect` (validated by the package that collects)")


@dataclass(frozen=True)
class Validated:
    """A config that passed every check, with the compiled loop and typed component params."""

    app: AppConfig
    compiled: CompiledLoop
    task: Any
    params: Mapping[str, BaseModel | None]  # by slot: env, scheduler, actor, verifier, planner


_SLOTS: dict[str, Registry[Any]] = {"env": ENVS, "scheduler": SCHEDULERS, "actor": ACTORS, "verifier": VERIFIERS, "planner": PLANNERS}


def compose(overrides: list[str] | None = None, config_dir: str | None = None) -> dict[str, Any]:
    """The resolved config for ``overrides``, composed exactly as ``esk`` composes it (Python API).

    ``config_dir`` adds a user config dir, like ``esk --config-dir``.
    """
    from hydra import compose as hydra_compose
    from hydra import initialize_config_module
    from omegaconf import OmegaConf

    from engine.app import config_guard

    config_guard.install()
    overrides = list(overrides or [])
    if config_dir is not None:
        overrides.append(f"hydra.searchpath=[file://{config_dir}]")
    with initialize_config_module(config_module="conf", version_base="1.3"):
        cfg = hydra_compose("config", overrides=overrides)
    return OmegaConf.to_container(cfg, resolve=True)  # type: ignore[return-value]


def validate_config(data: Mapping[str, Any]) -> Validated:
    """Validate a composed config (a plain dict, resolved) end to end."""
    from engine.app.config_guard import refuse_targets

    refuse_targets(dict(data))
    _finite(data, "")
    app = validate_model(AppConfig, dict(data), "")
    compiled = compile_loop(app.loop, "loop")
    params: dict[str, BaseModel | None] = {}
    for slot, registry in _SLOTS.items():
        component: ComponentConfig | None = getattr(app, slot)
        if component is None:
            params[slot] = None
            continue
        entry = registry.entry(component.name, f"{slot}.name")
        model = entry.meta.get("params")
        if model is None:
            if component.params():
                raise ConfigError(f"{slot}.{next(iter(component.params()))}", f"{slot} '{component.name}' takes no parameters")
            params[slot] = None
        else:
            params[slot] = validate_model(model, component.params(), slot)
    task = _validate_task(app)
    _check_components(app, compiled, params)
    return Validated(app, compiled, task, params)


def _finite(node: Any, path: str) -> None:
    """No NaN or infinity anywhere in the app config (the task's own fields are checked by its validator)."""
    if isinstance(node, float) and not math.isfinite(node):
        raise ConfigError(path, f"must be a finite number (got {node})", value=node, hint="write a number")
    if isinstance(node, Mapping):
        for k, v in node.items():
            key = f"{path}.{k}" if path else str(k)
            if key not in ("task", "hydra"):
                _finite(v, key)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            _finite(v, f"{path}[{i}]")


def _validate_task(app: AppConfig) -> Any:
    task = dict(app.task)
    world = task.pop("world", None) or next((n for n in ENVS if ENVS.entry(n).meta.get("default_world")), None)
    if world is not None and world != app.env.name:
        raise ConfigError(
            "task.world",
            f"task '{task.get('name', '?')}' is for env '{world}', but env is '{app.env.name}'",
            value=world,
            hint=f"add env={world} to the command line",
        )
    validator = ENVS.entry(app.env.name).meta.get("validate_task")
    return validator(task) if validator else task


def _check_components(app: AppConfig, compiled: CompiledLoop, params: Mapping[str, BaseModel | None]) -> None:
    """Cross-checks between components and the loop."""
    if app.verifier is not None:
        requestable = set().union(*(compiled.skills[s].routes for p in compiled.order for s in compiled.phases[p].skills))
        for route in VERIFIERS.entry(app.verifier.name).meta.get("routes", ()):
            if route not in requestable:
                raise ConfigError(
                    "verifier.name",
                    f"verifier '{app.verifier.name}' can answer '{route}', but no skill of the loop may request that route",
                    hint=f"declare loop.routes.{route} and list it in the verify skill's routes",
                )
    actor_horizon = getattr(params.get("actor"), "horizon", None)
    for name, skill in compiled.skills.items():
        horizon = skill.spec.params.get("horizon") or actor_horizon
        if skill.physical and horizon is not None and horizon > (skill.max_horizon or 0):
            raise ConfigError(
                f"loop.skills.{name}.chunk.max_horizon",
                f"the actor's chunks (H={horizon}) exceed max_horizon={skill.max_horizon}",
                hint="raise max_horizon or lower the horizon (actor.horizon or the skill's params.horizon)",
            )
    perturbations = ENVS.entry(app.env.name).meta.get("perturbations", ())
    for i, fault in enumerate(app.faults):
        if fault.physical and fault.kind.value not in perturbations:
            raise ConfigError(
                f"faults[{i}].kind",
                f"env '{app.env.name}' cannot perturb '{fault.kind.value}'",
                hint=f"it supports: {', '.join(perturbations) or 'none'}",
            )
    raise_all(fault_param_errors(app.faults, ENVS.entry(app.env.name).meta.get("fault_params", {})))


# ---------------------------------------------------------------- pydantic errors -> ConfigError


def validate_model(model: type[M], data: Any, prefix: str) -> M:
    """``model.model_validate(data)``, turning the first error into a :class:`ConfigError` with a key path."""
    try:
        return model.model_validate(data)
    except ValidationError as e:
        errors = _distinct([_config_error(model, one, data, prefix) for one in e.errors()])
        typos = {_sibling(err.path, err.value) for err in errors if err.message.startswith("required key is missing;")}
        raise_all([err for err in errors if err.path not in typos])  # a typo of a required key: said once, at the key
        raise  # unreachable: a ValidationError has at least one error


def _distinct(errors: list[ConfigError]) -> list[ConfigError]:
    """Every problem once: a union's members report the same key (or keys below it) several times."""
    by_path: dict[str, ConfigError] = {}
    for err in errors:
        by_path.setdefault(err.path, err)
    paths = list(by_path)
    return [e for p, e in by_path.items() if not any(p != q and p.startswith((q + ".", q + "[")) for q in paths)]


def _config_error(model: type[BaseModel], first: Any, data: Any, prefix: str) -> ConfigError:
    parts, _ = _walk(first["loc"], data)
    path = _join(prefix, parts)
    kind = first["type"]
    if kind == "extra_forbidden":
        allowed = _fields_at(model, parts[:-1], data)
        hint = did_you_mean(str(parts[-1]), allowed) if parts else ""
        listing = f"known keys: {', '.join(sorted(allowed))}" if allowed else ""
        return ConfigError(path, "unknown key", value=parts[-1] if parts else None, hint=" ".join(x for x in (hint, listing) if x))
    if kind == "missing":
        return _missing(model, parts, data, path)
    value = first.get("input")
    shown = f" (got {value!r})" if not isinstance(value, dict | list) else ""
    return ConfigError(path, f"{first['msg']}{shown}", value=value)


def _sibling(path: str, name: Any) -> str:
    parent = path.rsplit(".", 1)[0] if "." in path else ""
    return f"{parent}.{name}" if parent else str(name)


def _missing(model: type[BaseModel], parts: list[Any], data: Any, path: str) -> ConfigError:
    """A required key is missing: point at the sibling key that looks like a typo of it."""
    name = str(parts[-1]) if parts else ""
    siblings: Any = data
    for part in parts[:-1]:
        siblings = siblings[part] if isinstance(siblings, Mapping | list) else None
    known = set(_fields_at(model, parts[:-1], data))
    unknown = [str(k) for k in siblings if str(k) not in known] if isinstance(siblings, Mapping) else []
    close = difflib.get_close_matches(name, unknown, n=1, cutoff=0.6)
    if close:
        return ConfigError(
            path, f"required key is missing; '{close[0]}' looks like a typo of it", value=close[0], hint=f"rename '{close[0]}' to '{name}'"
        )
    return ConfigError(path, "required key is missing", hint=f"set it in the YAML or add {path}=VALUE to the command line")


def _walk(loc: tuple[Any, ...], data: Any) -> tuple[list[Any], Any]:
    """Keep the loc parts that are real keys of ``data`` (pydantic adds union-member tags)."""
    parts: list[Any] = []
    node = data
    for i, part in enumerate(loc):
        last = i == len(loc) - 1
        if isinstance(node, Mapping) and part in node or isinstance(node, list) and isinstance(part, int) and part < len(node):
            node = node[part]
            parts.append(part)
        elif last and isinstance(node, Mapping):
            parts.append(part)
    return parts, node


def _join(prefix: str, parts: list[Any]) -> str:
    out = prefix
    for p in parts:
        out = f"{out}[{p}]" if isinstance(p, int) else (f"{out}.{p}" if out else str(p))
    return out


def _fields_at(model: type[BaseModel], parts: list[Any], data: Any) -> list[str]:
    """Field names of the (sub)model reached by ``parts`` (empty when it is a free-form dict)."""
    current: Any = model
    for part in parts:
        if isinstance(part, int):
            continue
        fields = getattr(current, "model_fields", None)
        if fields is None:
            return []
        if part in fields:
            current = _model_of(fields[part].annotation)
        else:  # a dict value: descend into its value type
            current = current if isinstance(current, type) and issubclass(current, BaseModel) else None
            if current is None:
                return []
    fields = getattr(current, "model_fields", None)
    return [f.alias or n for n, f in fields.items()] if fields else []


def _model_of(annotation: Any) -> Any:
    """The BaseModel inside an annotation like ``X``, ``X | None``, ``list[X]`` or ``dict[str, X]``."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in reversed(getattr(annotation, "__args__", ()) or ()):
        found = _model_of(arg)
        if found is not None:
            return found
    return None
