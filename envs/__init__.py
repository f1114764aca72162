"""dm_control manipulation world: task specs (light) and the env adapter (imported lazily).

``envs.validate_task`` and ``envs.TaskSpec`` import neither dm_control nor MuJoCo; ``envs.make_env``
imports the simulator on first call.
"""

from __future__ import annotations

import logging
from typing import Any

from envs.task_spec import BUILTINS, TaskSpec, validate_task

logging.getLogger(__name__).addHandler(logging.NullHandler())

__all__ = ["BUILTINS", "TaskSpec", "make_env", "validate_task"]


def make_env(task: TaskSpec | dict[str, Any], **options: Any) -> Any:
    """Build a :class:`envs.dm_env.ManipulationEnv` for ``task`` (see that class for the options)."""
    from envs.dm_env import make_env as _make_env

    return _make_env(task, **options)
