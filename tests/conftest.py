"""Shared fixtures: built-in registrations, composing configs the way the CLI does, toy-world loops."""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from engine.plugins import load_all

load_all()

from tests.helpers import TOY, validated


@pytest.fixture
def toy() -> Iterator[Any]:
    """A validated toy-world config (no simulator)."""
    yield validated(TOY)
