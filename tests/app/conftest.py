"""Fixtures for the application-layer tests: ``esk`` in-process and as a real process, and a user config dir."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ESK = str(Path(sys.executable).parent / "esk")
Result = tuple[int, str, str]


@pytest.fixture
def esk() -> Callable[..., Result]:
    """``esk(*args)``: run the CLI in-process; (exit code, stdout, stderr)."""
    from tests.helpers import esk as run

    return run


@pytest.fixture
def esk_process() -> Callable[..., subprocess.CompletedProcess[str]]:
    """``esk_process(*args, env=None)``: the installed console script in a real process."""

    def run(*args: str, env: dict[str, str] | None = None, timeout: float = 300) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            [ESK, *args],
            capture_output=True,
            text=True,
            cwd=ROOT,
            stdin=subprocess.DEVNULL,
            timeout=timeout,
            env={**os.environ, **(env or {})},
            check=False,
        )

    return run


@pytest.fixture
def config_dir(tmp_path: Path) -> Callable[[str, str | bytes], Path]:
    """``config_dir("task/x.yaml", text)``: write a file into a user config dir (``--config-dir``); returns the dir."""
    root = tmp_path / "conf"
    root.mkdir()

    def write(rel: str, text: str | bytes) -> Path:
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8"))
        return root

    return write
