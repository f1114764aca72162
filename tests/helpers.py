"""Test helpers, in one shared place: composing configs as ``esk`` does, components by registered name,
an in-process ``esk``, an event recorder. Test modules import from here, never from each other.

Components come through the registries (``scheduler("rule", compiled)``), so the engine's own tests import
nothing from ``policies/``.
"""

from __future__ import annotations

import ast
import contextlib
import io
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from engine.runtime.artifacts import ArtifactStore, stamp_of

ROOT = Path(__file__).resolve().parents[1]

TOY = ["task=toy_pick", "env=toy", "actor.horizon=8"]


def compose(overrides: list[str] | None = None) -> dict[str, Any]:
    """The resolved config dict for ``overrides``, composed exactly as ``esk`` composes it (strict on)."""
    from engine.app.config import compose as compose_config

    overrides = list(overrides or [])
    if not any(o.startswith(("run.strict=", "+run.strict=")) for o in overrides):
        overrides.append("run.strict=true")  # the suite fails on a skill's unmapped exception
    return compose_config(overrides)


def validated(overrides: list[str] | None = None) -> Any:
    """Compose and validate."""
    from engine.app.config import validate_config

    return validate_config(compose(overrides))


def scheduler(name: str, compiled: Any, seed: int = 0, **params: Any) -> Any:
    """The scheduler registered as ``name``, built with ``params``."""
    from engine.registry import SCHEDULERS

    entry = SCHEDULERS.entry(name)
    return entry.fn(entry.meta["params"](**params), compiled, seed)


def planner(name: str = "template", env: Any = None, **params: Any) -> Any:
    """The planner registered as ``name``."""
    from engine.registry import PLANNERS

    entry = PLANNERS.entry(name)
    return entry.fn(entry.meta["params"](**params), env)


def esk(*args: str) -> tuple[int, str, str]:
    """Run ``esk ARGS`` in-process; return (exit code, stdout, stderr)."""
    from hydra.core.global_hydra import GlobalHydra

    from engine.app.cli import main

    out, err = io.StringIO(), io.StringIO()
    code = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main(list(args))
        except SystemExit as e:
            code = int(e.code or 0)
    GlobalHydra.instance().clear()
    return code, out.getvalue(), err.getvalue()


class Recorder:
    """An observer keeping every event."""

    def __init__(self) -> None:
        self.events: list[Any] = []

    def on_event(self, ev: Any) -> None:
        self.events.append(ev)

    def of(self, cls: type) -> list[Any]:
        """Events of one type, in order."""
        return [e for e in self.events if isinstance(e, cls)]


class Wrapped:
    """A scheduler that delegates to ``inner`` (tests subclass it to record or to fail on cue)."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def reset(self, seed: int) -> None:
        if hasattr(self.inner, "reset"):
            self.inner.reset(seed)

    def propose(self, view: Any) -> Any:
        return self.inner.propose(view)


def imports_in(package: str = "engine") -> Iterator[tuple[Path, list[str]]]:
    """(file, module names it imports) for every import statement anywhere in ``package``'s files."""
    for path in (ROOT / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                yield path, [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                yield path, [node.module or ""]


def fresh(store: ArtifactStore, kind: str) -> bool:
    """Freshness re-derived from provenance (not engine.runtime.artifacts.is_fresh)."""
    art = store.get(kind)
    if art is None:
        return False
    if kind in store.dag.volatile:
        stamp = stamp_of(art.value)
        ok = stamp >= store.world_at if (stamp is not None and store.world_at is not None) else art.world == store.world
        if not ok:
            return False
    return consistent(store, kind)


def consistent(store: ArtifactStore, kind: str) -> bool:
    art = store.get(kind)
    return art is not None and all((d := store.get(dep)) is not None and d.version == v and consistent(store, dep) for dep, v in art.deps)
