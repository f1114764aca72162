"""Hydra's joblib launcher, each job handed the config the main process composed for it.

``hydra/launcher=local`` runs a sweep on joblib's loky workers. Before launching, Hydra's sweeper composes
every sweep point in the main process to check the batch; Hydra's joblib launcher then has each worker
compose its job's config once more: about 0.55 s a job in the default benchmark sweep, every YAML file parsed
anew, and unchecked, as :mod:`engine.app.config_guard` is not installed in a worker before its job starts. This
launcher composes each job in the main process instead, where it is a cache hit of the sweeper's check (about
4 ms; the guard checked that composition), and sends it along with the job.

Heavy imports (joblib) live in :mod:`._launch`: Hydra imports every public module of ``hydra_plugins`` when
it scans for plugins.
"""

from __future__ import annotations

from collections.abc import Sequence

from hydra.core.utils import JobReturn
from hydra_plugins.hydra_joblib_launcher import joblib_launcher


class ComposedJoblibLauncher(joblib_launcher.JoblibLauncher):
    """Hydra's joblib launcher whose jobs get their config from the main process; same options (``hydra.launcher.*``)."""

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        """Compose every job here, then run them on the workers; their ``JobReturn``s in order."""
        from . import _launch

        return _launch.launch(self, job_overrides, initial_job_idx)
