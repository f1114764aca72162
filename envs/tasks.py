"""Load task YAMLs from ``conf/task`` (the Hydra ``task`` group) without Hydra, for tests and benchmarks.

The group also holds tasks for other worlds (``world: toy``); only dm_control tasks (no ``world`` key, or
``world: dm_control``) are listed and loaded here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from engine.errors import ConfigError, did_you_mean
from envs.task_spec import TaskSpec, validate_task

#: The packaged task group.
TASK_DIR = Path(__file__).resolve().parent.parent / "conf" / "task"
WORLD = "dm_control"


def _read(path: Path) -> dict[str, Any]:
    with path.open() as f:
        return yaml.safe_load(f) or {}


def task_names(directory: Path = TASK_DIR) -> list[str]:
    """Names of every dm_control task YAML in ``directory``, sorted."""
    return sorted(p.stem for p in directory.glob("*.yaml") if _read(p).get("world", WORLD) == WORLD)


def load_task(name: str, directory: Path = TASK_DIR) -> TaskSpec:
    """Read and validate ``directory/<name>.yaml`` (or a path to a YAML file)."""
    path = Path(name) if name.endswith(".yaml") else directory / f"{name}.yaml"
    if not path.is_file():
        known = task_names(directory)
        raise ConfigError("task", f"no task named '{name}'", value=name, hint=did_you_mean(name, known) or f"known: {', '.join(known)}")
    cfg = _read(path)
    if cfg.pop("world", WORLD) != WORLD:
        raise ConfigError("task.world", f"task '{name}' is not a dm_control task", value=name)
    return validate_task(cfg)
