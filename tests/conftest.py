"""Shared fixtures: built-in registrations, composing configs the way the CLI does, toy-world loops."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from typing import Any

import absl.logging
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

# absl (imported by dm_control) makes its log handler on the sys.stderr of the moment, and closes that stream
# when logging is reconfigured (Hydra's dictConfig in an in-process `esk run`) unless it is a std stream.
# Under pytest's capture that would close the session's capture stream: point absl at the real stderr.
absl.logging.get_absl_handler().python_handler.stream = sys.__stderr__

from engine.plugins import load_all

load_all()

from tests.helpers import TOY, validated


@pytest.fixture
def toy() -> Iterator[Any]:
    """A validated toy-world config (no simulator)."""
    yield validated(TOY)
