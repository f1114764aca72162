"""Hydra's joblib launcher, each job handed the config the main process composed for it.

``hydra/launcher=local`` runs a sweep on joblib's loky workers. Before launching, Hydra's sweeper composes
every sweep point in the main process to check the batch; Hydra's joblib launcher then has each worker
compose its job's config once more: about 0.55 s a job in the default benchmark sweep, every YAML file parsed
anew, and unchecked, as :mod:`engine.app.config_guard` is not installed in a worker before its job starts. This
launcher composes each job in the main process instead, where it is a cache hit of the sweeper's check (about
4 ms; the guard checked that composition), and sends it along pickled.

Heavy imports (joblib) live in :mod:`._launch`: Hydra imports every public module of ``hydra_plugins`` when
it scans for plugins.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from typing import Any

from hydra.core.utils import JobReturn
from hydra.types import HydraContext, TaskFunction
from hydra_plugins.hydra_joblib_launcher import joblib_launcher
from omegaconf import DictConfig


class ComposedJoblibLauncher(joblib_launcher.JoblibLauncher):
    """Hydra's joblib launcher whose jobs get their config from the main process; same options (``hydra.launcher.*``)."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._warming: Any = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        """Hydra's setup, then spawn the workers and start their warm-up while the sweeper checks the batch."""
        from . import _launch

        super().setup(hydra_context=hydra_context, task_function=task_function, config=config)
        self._warming = _launch.start_workers(dict(self.joblib))
        if self._warming is not None:
            # If the sweeper refuses the batch no launch collects the warm-up: kill the workers at exit. Loky joins
            # its executor in threading's exit hooks (before atexit's), so this one goes there too, as loky's does.
            threading._register_atexit(self._abandon)  # type: ignore[attr-defined]

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        """Wait for the warm-up, compose every job here, then run them on the same workers; ``JobReturn``s in order."""
        from . import _launch

        warming, self._warming = self._warming, None
        _launch.finish(warming)
        return _launch.launch(self, job_overrides, initial_job_idx)

    def _abandon(self) -> None:
        from . import _launch

        warming, self._warming = self._warming, None
        _launch.abandon(warming)
