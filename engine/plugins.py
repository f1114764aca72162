"""Which modules register things: ``embodiedskills.plugins`` entry points, and modules the user names.

The built-in skills, phases, schedulers and components are entry points of this very package (see
``pyproject.toml``), so the core names no upper layer. User plugins are Python modules the *user* names —
through the same entry-point group of an installed package, or the ``ESK_PLUGINS`` environment variable
(comma-separated module names) — never through YAML, which only names registered things.
"""

from __future__ import annotations

import importlib
import logging
import os
from importlib.metadata import entry_points

from engine.errors import EskError

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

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


def load_all() -> None:
    """Import every plugin module: entry points (built-ins first), then ``ESK_PLUGINS`` (idempotent)."""
    eps = sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda ep: (not ep.value.startswith(_OWN), ep.name))
    for ep in eps:
        _import(ep.value.split(":")[0], f"entry point {ep.name}")
    for name in filter(None, (n.strip() for n in os.environ.get(ENV_VAR, "").split(","))):
        _import(name, ENV_VAR)


#: This package's own top-level modules, loaded before third-party plugins.
_OWN = ("phases", "skills", "policies", "envs", "engine")
