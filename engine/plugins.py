"""Which modules register things: the built-in packages, listed explicitly, and user plugins.

User plugins are Python modules the *user* names — through the ``embodiedskills.plugins`` entry-point
group of an installed package, or the ``ESK_PLUGINS`` environment variable (comma-separated module
names) — never through YAML, which only names registered things.
"""

from __future__ import annotations

import importlib
import logging
import os
from importlib.metadata import entry_points

from engine.errors import EskError

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: Modules whose import registers the built-in skills, predicates, effects, schedulers and components.
BUILTIN_MODULES = ("phases", "skills", "engine.schedulers", "engine.testing", "policies.components", "envs.registration")
ENTRY_POINT_GROUP = "embodiedskills.plugins"
ENV_VAR = "ESK_PLUGINS"

_loaded: set[str] = set()


def _import(name: str, origin: str) -> None:
    if name in _loaded:
        return
    try:
        importlib.import_module(name)
    except ImportError as e:
        raise EskError(f"cannot import plugin module '{name}' ({origin}): {e}") from e
    _loaded.add(name)


def load_builtins() -> None:
    """Import the built-in registering modules (idempotent)."""
    for name in BUILTIN_MODULES:
        _import(name, "built-in")


def load_plugins() -> None:
    """Import user plugin modules from entry points and ``ESK_PLUGINS`` (idempotent)."""
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        _import(ep.value.split(":")[0], f"entry point {ep.name}")
    for name in filter(None, (n.strip() for n in os.environ.get(ENV_VAR, "").split(","))):
        _import(name, ENV_VAR)


def load_all() -> None:
    """Built-ins, then user plugins."""
    load_builtins()
    load_plugins()
