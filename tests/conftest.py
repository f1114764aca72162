"""Shared fixtures: built-in registrations, composing configs the way the CLI does, toy-world loops."""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from engine.plugins import load_all  # noqa: E402

load_all()

TOY = ["task=toy_pick", "env=toy", "actor.horizon=8"]


def compose(overrides: list[str] | None = None) -> dict[str, Any]:
    """The resolved config dict for ``overrides``, composed exactly as ``esk`` composes it."""
    from engine.app.config import compose as compose_config

    return compose_config(overrides)


def validated(overrides: list[str] | None = None) -> Any:
    """Compose and validate."""
    from engine.app.config import validate_config

    return validate_config(compose(overrides))


@pytest.fixture
def toy() -> Iterator[Any]:
    """A validated toy-world config (no simulator)."""
    yield validated(TOY)
