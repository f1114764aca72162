"""``esk schema task|loop``: the reference of a config format, generated from its pydantic models and the
registries (every field with its type, default and meaning; every registered name), printed as markdown.

``docs/task-format.md`` and ``docs/loop-format.md`` are this output, kept in sync by a test; regenerate
them with ``esk schema task > docs/task-format.md`` (and ``loop``). The task format belongs to the
env: its registration supplies ``task_reference`` (the dm_control adapter's lives in ``envs/reference.py``).
"""

from __future__ import annotations

import inspect
import sys
import typing
from collections.abc import Callable, Iterable
from enum import Enum
from typing import Any

import hydra
from omegaconf import DictConfig
from pydantic import BaseModel
from pydantic_core import PydanticUndefined

from engine.app.cli import CONFIG
from engine.errors import ConfigError, did_you_mean

FORMATS = ("task", "loop")


def _cell(text: str) -> str:
    """Text safe inside a markdown table cell."""
    return text.replace("|", "\\|")


def type_name(annotation: Any) -> str:
    """A short readable type: ``list[str]``, ``float | None``, ``'box' | 'cylinder'``, a model's name."""
    if annotation is type(None):
        return "null"
    if isinstance(annotation, type):
        if issubclass(annotation, Enum):
            return " | ".join(repr(m.value) for m in annotation)
        return annotation.__name__
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Annotated:
        return type_name(args[0])
    if origin is typing.Literal:
        return " | ".join(repr(a) for a in args)
    if origin in (typing.Union, getattr(__import__("types"), "UnionType", None)):
        return " | ".join(type_name(a) for a in args)
    if origin is not None:
        name = getattr(origin, "__name__", str(origin))
        if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
            return f"tuple[{type_name(args[0])}, ...]"
        return f"{name}[{', '.join(type_name(a) for a in args)}]"
    return str(annotation).replace("typing.", "")


def _default(field: Any) -> str:
    if field.is_required():
        return "**required**"
    value = field.default if field.default is not PydanticUndefined else (field.default_factory() if field.default_factory else None)
    if isinstance(value, BaseModel):
        return "(see below)"
    if isinstance(value, Enum):
        value = value.value
    text = repr(value) if isinstance(value, str) else str(value).replace("'", "")
    return f"`{text}`"


def _doc(obj: Any) -> str:
    return " ".join(inspect.cleandoc(obj.__doc__ or "").split())


def _models_in(annotation: Any) -> Iterable[type[BaseModel]]:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        yield annotation
    for arg in typing.get_args(annotation):
        yield from _models_in(arg)


def model_reference(model: type[BaseModel], path: str, seen: set[type] | None = None) -> list[str]:
    """Markdown sections for ``model`` (at key path ``path``) and every model nested in it."""
    seen = set() if seen is None else seen
    if model in seen:
        return []
    seen.add(model)
    lines = [f"### `{path}` — {model.__name__}", "", _doc(model), "", "| key | type | default | meaning |", "|---|---|---|---|"]
    nested: list[tuple[type[BaseModel], str]] = []
    for name, field in model.model_fields.items():
        key = field.alias or name
        meaning = " ".join((field.description or "").split())
        lines.append(f"| `{key}` | `{_cell(type_name(field.annotation))}` | {_cell(_default(field))} | {_cell(meaning)} |")
        for sub in _models_in(field.annotation):
            container = typing.get_origin(field.annotation)
            suffix = (
                ".<name>"
                if container is dict or "dict[" in type_name(field.annotation)
                else "[i]"
                if "list[" in type_name(field.annotation)
                else ""
            )
            nested.append((sub, f"{path}.{key}{suffix}"))
    lines.append("")
    for sub, sub_path in nested:
        lines += model_reference(sub, sub_path, seen)
    return lines


def registry_table(title: str, entries: Iterable[tuple[str, str]], note: str = "") -> list[str]:
    """A two-column table of registered names and what they do."""
    lines = [f"### {title}", ""]
    if note:
        lines += [note, ""]
    lines += ["| name | what it does |", "|---|---|"]
    lines += [f"| `{_cell(name)}` | {_cell(' '.join(doc.split())) or '–'} |" for name, doc in entries]
    return [*lines, ""]


def _signature(fn: Callable[..., Any], skip: int = 1) -> str:
    params = list(inspect.signature(fn).parameters.values())[skip:]
    return ", ".join(
        p.name + ("" if p.default is inspect.Parameter.empty else f"={p.default!r}")
        for p in params
        if p.kind is p.KEYWORD_ONLY or p.kind is p.POSITIONAL_OR_KEYWORD
    )


def loop_reference() -> str:
    """The loop format: LoopSpec and its parts, then every registered skill, predicate and route effect."""
    from engine.plugins import load_all
    from engine.registry import EFFECTS, PREDICATES, SKILLS
    from engine.spec.loop import LoopSpec

    load_all()
    lines = [
        "# Loop format reference",
        "",
        "Generated by `esk schema loop` from the pydantic models in `engine/spec/loop.py` and the registries; do not edit by hand",
        "(a test keeps this page in sync). The living example is `conf/loop/default.yaml`.",
        "",
        "## Keys",
        "",
        *model_reference(LoopSpec, "loop"),
        "## Registered names",
        "",
        *registry_table("Skills (`loop.skills.<name>.fn`)", ((n, _doc(SKILLS.get(n))) for n in SKILLS)),
        *registry_table(
            "Predicates (`requires:` and `exit:` entries, `{name: {args}}`)",
            ((f"{n}({_signature(PREDICATES.get(n))})", _doc(PREDICATES.get(n))) for n in PREDICATES),
        ),
        *registry_table("Route effects (`loop.routes.<name>.effect`)", ((n, _doc(EFFECTS.get(n))) for n in EFFECTS)),
    ]
    return "\n".join(lines).rstrip() + "\n"


def task_reference(env: str = "dm_control") -> str:
    """The task format of ``env`` (its registration's ``task_reference``)."""
    from engine.plugins import load_all
    from engine.registry import ENVS

    load_all()
    make = ENVS.entry(env, "env.name").meta.get("task_reference")
    if make is None:
        raise ConfigError("env.name", f"env '{env}' publishes no task reference", value=env)
    return make()


def reference(what: str, env: str = "dm_control") -> str:
    """``task`` or ``loop`` reference as markdown."""
    if what not in FORMATS:
        raise ConfigError(
            "schema.what",
            f"unknown format '{what}'",
            value=what,
            hint=(did_you_mean(what, FORMATS) + f" formats: {', '.join(FORMATS)}").strip(),
        )
    return task_reference(env) if what == "task" else loop_reference()


@hydra.main(**CONFIG)
def schema_app(cfg: DictConfig) -> None:
    """``esk schema task|loop``."""
    spec = cfg.get("schema") or {}
    what = spec.get("what")
    if not what:
        raise ConfigError("schema.what", "which format?", hint="usage: esk schema task | esk schema loop")
    sys.stdout.write(reference(str(what), str(cfg.env.name)))
