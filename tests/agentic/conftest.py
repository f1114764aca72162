"""Fixtures for the agentic-layer tests: real toy-world runs (expert actor, oracle verifier, rule or random scheduler,
injected faults), traced with values, written as `esk run` writes them."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from engine.plugins import load_all

load_all()

ESK = [sys.executable, "-c", "from engine.app.cli import main; main()"]
DROP = "faults=[{kind: drop_held, at_chunk: 3, probability: 0.5}]"
NAN = "faults=[{kind: nan_chunk, probability: 0.2, times: 2}]"

TINY_SCHED = {
    "name": "scheduler",
    "steps": 40,
    "batch_size": 128,
    "lr": 3e-3,
    "weight_decay": 1e-4,
    "hidden": 32,
    "layers": 2,
    "eval_fraction": 0.25,
    "eval_every": 20,
    "checkpoint_every": 20,
    "threads": 1,
    "resume": True,
    "teachers": ["rule"],
    "negative_weight": 0.5,
    "episodes": None,
}
TINY_VERIFIER = {
    "name": "verifier",
    "steps": 40,
    "batch_size": 128,
    "lr": 3e-3,
    "weight_decay": 1e-4,
    "hidden": 32,
    "layers": 2,
    "text_dim": 16,
    "eval_fraction": 0.25,
    "eval_every": 20,
    "checkpoint_every": 20,
    "threads": 1,
    "resume": True,
}


def esk(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """Run the esk CLI in a subprocess."""
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    return subprocess.run([*ESK, *args], capture_output=True, text=True, cwd=cwd, env=env, timeout=300, check=False)


def run_into(out: Path, overrides: list[str]) -> dict[str, Any]:
    """``esk run`` through its Python entry (same code as the verb): summary.json, config.yaml, traces/."""
    from omegaconf import OmegaConf

    from engine import compose, run_episodes, validate_config

    resolved = compose([*overrides, "run.progress=false"])
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(resolved)), encoding="utf-8")
    return run_episodes(validate_config(resolved), resolved, out)


@pytest.fixture(scope="session")
def toy_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Toy-world runs: clean, with dropped objects, with corrupted chunks (rule scheduler), and a random scheduler."""
    root = tmp_path_factory.mktemp("toy_runs")
    runs = {
        "clean": ["+experiment=toy", "run.episodes=4", "seed=0"],
        "drop": ["+experiment=toy", "run.episodes=6", "seed=1000", DROP],
        "nan": ["+experiment=toy", "run.episodes=4", "seed=2000", NAN],
        "random": ["+experiment=toy", "run.episodes=3", "seed=3000", "scheduler=random", "loop.budgets.steps=120"],
    }
    for name, overrides in runs.items():
        run_into(root / name, overrides)
    return {name: root / name for name in runs}
