"""GRPO's rollouts on worker processes (``learner.grpo.workers``): joblib's loky backend, as ``hydra/launcher=local``.

Each iteration's G×M rollouts and the evaluation episodes are split into contiguous shares, ``SHARES`` per worker
(a worker slowed by another process on its core hands the rest to the others), taken by whichever is free. A worker
builds the rollout loop (env, actor, verifier, planner) once, from the config the main process composed (so an
``esk train`` inside a Hydra app and a fresh worker roll out the same config), and keeps it warm across iterations
in a per-process cache keyed by that config; every share carries the scheduler's current weights (numpy arrays)
and the exact sampler seed of each rollout, so the records that come back, in order, are the serial path's.
Workers run torch on one thread. The pool is this run's own (not joblib's process-wide reusable executor), shut
down when training ends, which releases the workers' envs.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from typing import Any

from engine import ConfigError

#: Per worker process: config key -> (rollouts, net, {(mask, sample, temperature): scheduler}).
_WARM: dict[str, tuple[Any, Any, dict[tuple[bool, bool, float], Any]]] = {}

SHARES = 4  # shares per worker and call
_ONE_THREAD = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


@dataclass(frozen=True)
class Job:
    """One episode to roll out: env seed, episode index, the scheduler's sampler seed and mode."""

    seed: int
    episode: int
    sampler: int
    mask: bool
    sample: bool
    temperature: float = 1.0


def worker_count(value: Any) -> int:
    """``learner.grpo.workers`` as a process count: a positive int, or -1 for every core (joblib's ``n_jobs``)."""
    if isinstance(value, int) and not isinstance(value, bool) and (value >= 1 or value == -1):
        return value if value >= 1 else max(os.cpu_count() or 1, 1)
    raise ConfigError(
        "learner.grpo.workers",
        f"{value!r} is not a number of rollout worker processes",
        value=value,
        hint="use 1 (serial, in this process), N > 1 worker processes, or -1 for every core",
    )


def run_jobs(rollouts: Any, scheduler_of: Any, jobs: list[Job]) -> list[Any]:
    """Roll out ``jobs`` in order; ``scheduler_of(job)`` gives the scheduler, whose sampler seed is set per job."""
    out = []
    for job in jobs:
        sched = scheduler_of(job)
        sched.sample, sched.seed = job.sample, job.sampler
        out.append(rollouts.run(sched, job.seed, episode=job.episode))
    return out


def _share(key: str, config: dict[str, Any], sched_config: dict[str, Any], weights: dict[str, Any], jobs: list[Job]) -> list[Any]:
    """A worker's share: warm the loop for ``config`` once, load ``weights``, roll out ``jobs``."""
    import torch

    from learning.agentic.deploy import LearnedScheduler, build_net
    from learning.agentic.grpo import Rollouts

    torch.set_num_threads(1)
    if key not in _WARM:
        from engine.plugins import load_all

        load_all()
        _WARM[key] = (Rollouts(config=config), build_net(sched_config), {})
    rollouts, net, schedulers = _WARM[key]
    net.load_state_dict({k: torch.from_numpy(v) for k, v in weights.items()})
    net.eval()

    def scheduler_of(job: Job) -> Any:
        mode = (job.mask, job.sample, job.temperature)
        if mode not in schedulers:
            schedulers[mode] = LearnedScheduler(
                net, sched_config, rollouts.v.compiled, mask=job.mask, sample=job.sample, temperature=job.temperature
            )
        return schedulers[mode]

    return run_jobs(rollouts, scheduler_of, jobs)


class RolloutPool:
    """``workers`` loky processes rolling out one config with the current weights of a scheduler net."""

    def __init__(self, config: dict[str, Any], sched_config: dict[str, Any], workers: int) -> None:
        from joblib.externals.loky import ProcessPoolExecutor

        self.config, self.sched_config, self.workers = config, sched_config, workers
        self.key = hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()
        self.executor = ProcessPoolExecutor(max_workers=workers, env=_ONE_THREAD)

    def run(self, net: Any, jobs: list[Job]) -> list[Any]:
        """The ``Rollout`` of every job, in the order of ``jobs``."""
        weights = {k: v.detach().cpu().numpy().copy() for k, v in net.state_dict().items()}
        n = max(-(-len(jobs) // (SHARES * self.workers)), 1)
        shares = [jobs[i : i + n] for i in range(0, len(jobs), n)]
        futures = [self.executor.submit(_share, self.key, self.config, self.sched_config, weights, s) for s in shares]
        return [r for f in futures for r in f.result()]

    def close(self) -> None:
        """Stop the workers (their envs go with them)."""
        self.executor.shutdown(wait=True)
