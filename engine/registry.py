"""Small explicit registries: YAML names registered things, never import paths.

A registry maps a name to a callable plus metadata. ``@REGISTRY.register("name", **meta)`` registers and
returns the function unchanged, and raises on a duplicate name. Components that need heavy libraries
(torch, MuJoCo) register a light *factory* and import the heavy module inside it, so looking a name up —
as ``esk check`` does — never imports them.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

from engine.errors import EskError, unknown_name

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

F = TypeVar("F", bound=Callable[..., Any])


@dataclass(frozen=True)
class Entry(Generic[F]):
    """One registered callable and its metadata (e.g. a params model, the routes it can emit)."""

    name: str
    fn: F
    meta: dict[str, Any] = field(default_factory=dict)


_plugins_loaded = False


def _ensure_plugins() -> None:
    """Load the registered plugins (built-ins included) before the first lookup."""
    global _plugins_loaded
    if not _plugins_loaded:
        _plugins_loaded = True
        from engine.plugins import load_all

        load_all()


class Registry(Generic[F]):
    """A named table of callables, filled by a decorator and read by the compiler.

    Lookups load the ``embodiedskills.plugins`` entry points first, so the public API works without an
    explicit ``load_all()``.
    """

    def __init__(self, kind: str) -> None:
        self.kind = kind
        self._entries: dict[str, Entry[F]] = {}

    def register(self, name: str, **meta: Any) -> Callable[[F], F]:
        """Register the decorated callable under ``name``; raise if the name is taken."""

        def decorator(fn: F) -> F:
            if name in self._entries:
                raise EskError(f"{self.kind} '{name}' is already registered by {self._entries[name].fn!r}")
            self._entries[name] = Entry(name, fn, dict(meta))
            return fn

        return decorator

    def entry(self, name: str, path: str = "") -> Entry[F]:
        """Look ``name`` up; raise a :class:`~engine.errors.RegistryError` naming ``path`` if unknown."""
        _ensure_plugins()
        try:
            return self._entries[name]
        except KeyError:
            raise unknown_name(path, self.kind, name, self._entries) from None

    def get(self, name: str, path: str = "") -> F:
        """The callable registered as ``name``."""
        return self.entry(name, path).fn

    def unregister(self, name: str) -> None:
        """Remove ``name`` (for tests that register throw-away entries)."""
        self._entries.pop(name, None)

    def __contains__(self, name: object) -> bool:
        _ensure_plugins()
        return name in self._entries

    def __iter__(self) -> Iterator[str]:
        _ensure_plugins()
        return iter(sorted(self._entries))

    def __len__(self) -> int:
        _ensure_plugins()
        return len(self._entries)


#: Skill callables: ``fn(ctx: SkillContext, **payload) -> SkillResult | None``.
SKILLS: Registry[Callable[..., Any]] = Registry("skill")
#: Prerequisite / exit-evidence predicates: ``fn(view: StateView, **args) -> bool``.
PREDICATES: Registry[Callable[..., bool]] = Registry("predicate")
#: Route effects: ``fn(ctx: EffectContext) -> str | None`` (a redirect route name, or None).
EFFECTS: Registry[Callable[..., Any]] = Registry("route effect")
#: Schedulers: ``factory(params, compiled, seed) -> Scheduler``.
SCHEDULERS: Registry[Callable[..., Any]] = Registry("scheduler")
#: Environment adapters: ``factory(params, task, seed) -> EnvAdapter``.
ENVS: Registry[Callable[..., Any]] = Registry("env")
#: Low-level actors: ``factory(params, env) -> Actor``.
ACTORS: Registry[Callable[..., Any]] = Registry("actor")
#: Verifiers: ``factory(params, env) -> Verifier``.
VERIFIERS: Registry[Callable[..., Any]] = Registry("verifier")
#: Planners: ``factory(params, env) -> Planner``.
PLANNERS: Registry[Callable[..., Any]] = Registry("planner")
#: Plan verbs (``approach``, ``carry``…): ``fn`` is the scripted expert's behaviour; ``meta`` carries ``doc``,
#: ``holds`` (the object is in the hand throughout), ``grasps`` (the hand takes the object), ``moves`` (the
#: hand travels to a target) and ``done`` (the oracle's check). Task validation asks this registry.
PLAN_VERBS: Registry[Callable[..., Any]] = Registry("plan verb")
