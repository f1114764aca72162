"""Fixtures for the learning tests: a tiny collection (2 expert episodes), its dataset, a few training steps."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from engine.plugins import load_all

load_all()  # the learned actor arrives through this package's entry point

ESK = [sys.executable, "-c", "from engine.app.cli import main; main()"]
#: A small network and a few steps: tests check the plumbing, benchmarks the learning.
TINY = {
    "name": "actor",
    "kind": "features",
    "steps": 30,
    "batch_size": 64,
    "lr": 1e-3,
    "weight_decay": 1e-4,
    "hidden": 64,
    "layers": 2,
    "text_dim": 16,
    "chunk": 16,
    "eval_fraction": 0.5,
    "eval_every": 10,
    "checkpoint_every": 10,
    "threads": 1,
    "successes_only": False,
    "tasks": None,
    "episodes_per_task": None,
    "resume": True,
}


def esk(*args: str, cwd: Path | None = None, check: bool = False) -> subprocess.CompletedProcess[str]:
    """Run the esk CLI in a subprocess."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    proc = subprocess.run([*ESK, *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=300, check=False)
    if check and proc.returncode != 0:
        raise AssertionError(f"esk {' '.join(args)} exited {proc.returncode}: {proc.stderr[-2000:]}")
    return proc


def validated(overrides: list[str]) -> Any:
    """A validated config, composed as the CLI composes it."""
    from engine import compose, validate_config

    return validate_config(compose(overrides))


def collect_into(out: Path, overrides: list[str]) -> dict[str, Any]:
    """``esk collect`` through its Python entry (same code as the verb)."""
    from engine import compose, validate_config
    from learning.collect import collect

    resolved = compose(overrides)
    return collect(validate_config(resolved), resolved, out, log=lambda m: None)


@pytest.fixture(scope="session")
def collected(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two recorded expert episodes of lift_brick (seeds 0, 1)."""
    out = tmp_path_factory.mktemp("collect") / "run"
    collect_into(out, ["task=lift_brick", "run.episodes=2", "seed=0"])
    return out


@pytest.fixture(scope="session")
def dataset(collected: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The LeRobot dataset of :func:`collected` (with the language columns)."""
    from learning.build import build

    out = tmp_path_factory.mktemp("ds") / "lift"
    build([str(collected)], out, language=True, progress=False, log=lambda m: None)
    return out


@pytest.fixture(scope="session")
def trained(dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A features actor trained a few steps on :func:`dataset`; returns the training dir."""
    from learning.train import train

    out = tmp_path_factory.mktemp("train") / "run"
    train(dict(TINY), str(dataset), out, seed=0, progress=False, log=lambda m: None)
    return out


@pytest.fixture
def run_esk() -> Any:
    """``run_esk(*args)``: the esk CLI in a subprocess."""
    return esk


@pytest.fixture
def collect_run() -> Any:
    """``collect_run(out, overrides)``: a recorded collection into ``out``."""
    return collect_into


@pytest.fixture
def tiny() -> Iterator[dict[str, Any]]:
    """A copy of the tiny learner config."""
    yield dict(TINY)
