"""The launch of :class:`~hydra_plugins.esk_launcher.composed_joblib.ComposedJoblibLauncher`.

:func:`launch` is Hydra's ``hydra_joblib_launcher._core.launch`` (hydra-joblib-launcher 1.2) with one change:
each job gets its config composed in the main process instead of composing it in the worker.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, configure_log, filter_overrides, setup_globals
from hydra.types import HydraContext
from hydra_plugins.hydra_joblib_launcher import _core
from joblib import Parallel, delayed
from omegaconf import DictConfig

log = logging.getLogger(__name__)


def _options(joblib_cfg: dict[str, Any]) -> dict[str, Any]:
    """``Parallel``'s arguments as Hydra's launcher passes them."""
    cfg = {**joblib_cfg, "backend": "loky"}  # Hydra's launcher hard-codes loky too
    _core.process_joblib_cfg(cfg)
    return cfg


class _Composed:
    """A job's config loader in a worker: the config the main process composed for this job."""

    def __init__(self, sweep_config: DictConfig) -> None:
        self.sweep_config = sweep_config

    def load_sweep_config(self, master_config: DictConfig, sweep_overrides: list[str]) -> DictConfig:
        """The job's composed config (``master_config`` and ``sweep_overrides`` composed it in the main process)."""
        del master_config, sweep_overrides
        return self.sweep_config


def execute_job(
    idx: int,
    overrides: Sequence[str],
    hydra_context: HydraContext,
    config: DictConfig,
    task_function: Any,
    singleton_state: dict[Any, Any],
    sweep_config: DictConfig,
) -> JobReturn:
    """Hydra's ``execute_job``, its config composed already."""
    context = HydraContext(config_loader=_Composed(sweep_config), callbacks=hydra_context.callbacks)  # type: ignore[arg-type]
    return _core.execute_job(idx, overrides, context, config, task_function, singleton_state)


def launch(launcher: Any, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
    """Run the jobs on loky workers; returns their ``JobReturn``s in order."""
    setup_globals()
    assert launcher.config is not None and launcher.task_function is not None and launcher.hydra_context is not None
    configure_log(launcher.config.hydra.hydra_logging, launcher.config.hydra.verbose)
    sweep_dir = Path(str(launcher.config.hydra.sweep.dir))
    sweep_dir.mkdir(parents=True, exist_ok=True)
    joblib_cfg = launcher.joblib = _options(launcher.joblib)
    log.info("Joblib.Parallel(%s) is launching %d jobs", ",".join(f"{k}={v}" for k, v in joblib_cfg.items()), len(job_overrides))
    log.info("Launching jobs, sweep output dir : %s", sweep_dir)
    for idx, overrides in enumerate(job_overrides):
        log.info("\t#%d : %s", idx, " ".join(filter_overrides(overrides)))
    loader = launcher.hydra_context.config_loader
    # the sweeper composed each of these to check the batch: here they are cache hits (engine.app.config_guard);
    # joblib hands each to its worker as it hands over every other argument
    configs = [loader.load_sweep_config(launcher.config, list(o)) for o in job_overrides]
    context = HydraContext(config_loader=None, callbacks=launcher.hydra_context.callbacks)  # type: ignore[arg-type]
    singleton_state = Singleton.get_state()
    runs = Parallel(**joblib_cfg)(
        delayed(execute_job)(initial_job_idx + idx, overrides, context, launcher.config, launcher.task_function, singleton_state, cfg)
        for idx, (overrides, cfg) in enumerate(zip(job_overrides, configs, strict=True))
    )
    assert isinstance(runs, list) and all(isinstance(run, JobReturn) for run in runs)
    return runs
