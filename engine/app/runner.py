"""Build components from a validated config and run episodes into a run dir (summary.json + traces).

Run dir layout::

    summary.json            task, per-episode rows, success_rate, ... (see engine.app.rundir)
    episodes.jsonl          one row per finished episode, appended as it finishes (what a resume reads)
    config.yaml             the resolved config (secrets from ${oc.env:...} redacted)
    .hydra/                 Hydra's config, hydra.yaml and overrides, written once the config is valid
    traces/episode_0000.jsonl (+ episode_0000.arrays/ for large arrays)

Episode ``i`` uses seed ``seed + i``. A rerun in the same dir with the same config skips the episodes
the dir already holds (``run.resume``), so an interrupted run or sweep never loses or double-counts one; a
different config there is refused (see :mod:`engine.app.rundir`).
"""

from __future__ import annotations

import atexit
import json
import logging
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from engine.app.config import Validated
from engine.app.rundir import SUMMARY, RunDir, config_hash, load_summary
from engine.record.trace import REDACTED, TraceWriter
from engine.registry import ACTORS, ENVS, PLANNERS, SCHEDULERS, VERIFIERS, Registry
from engine.report.explain import FailureExplainer
from engine.runtime.faults import FaultInjector, with_faults
from engine.runtime.loop import AgentLoop, EpisodeResult
from engine.runtime.wrappers import Timed, TimedEnv

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

__all__ = [
    "SUMMARY",
    "Components",
    "build_components",
    "build_loop",
    "config_hash",
    "load_summary",
    "open_run_dir",
    "run_episodes",
    "warm_env",
]


@dataclass
class Components:
    """Everything an AgentLoop needs besides the compiled loop."""

    env: Any
    scheduler: Any
    actor: Any
    verifier: Any
    planner: Any
    faults: FaultInjector | None


def _make(registry: Registry[Any], v: Validated, slot: str, *args: Any) -> Any:
    component = getattr(v.app, slot)
    if component is None:
        return None
    return registry.get(component.name, f"{slot}.name")(v.params[slot], *args)


def build_components(v: Validated, env: Any = None) -> Components:
    """Instantiate env (unless given), scheduler, actor, verifier and planner from their registries."""
    env = env if env is not None else _make(ENVS, v, "env", v.task)
    if v.app.fork:
        from engine.app.fork import ForkedEnv

        env = ForkedEnv(env, v.app.fork)
    return Components(
        env=env,
        scheduler=_make(SCHEDULERS, v, "scheduler", v.compiled, v.app.seed),
        actor=_make(ACTORS, v, "actor", env),
        verifier=_make(VERIFIERS, v, "verifier", env),
        planner=_make(PLANNERS, v, "planner", env),
        faults=None,
    )


def build_loop(v: Validated, observers: Iterable[Any] = (), env: Any = None) -> tuple[AgentLoop, Components]:
    """An AgentLoop wired to freshly built components, wrapped for fault injection and timing (``env``: reuse this one)."""
    c = build_components(v, env)
    actor, env = c.actor, c.env
    action_spec = getattr(actor, "action_spec", None) or env.action_spec
    if v.app.faults:
        actor, env, c.faults = with_faults(actor, env, list(v.app.faults), v.app.seed)
    timers: Counter[str] = Counter()
    timed = {
        k: Timed(x, timers, k) if x is not None else None for k, x in (("actor", actor), ("verifier", c.verifier), ("planner", c.planner))
    }
    loop = AgentLoop(
        v.compiled,
        TimedEnv(env, timers, "env"),
        c.scheduler,
        observers=list(observers),
        strict=v.app.run.strict,
        timers=timers,
        action_spec=action_spec,
        **timed,
    )
    if c.faults is not None:
        c.faults.on_fire = loop.note_fault
    return loop, c


class _Totals:
    """Aggregates kept up to date row by row (the cost of an episode does not grow with the run)."""

    def __init__(self) -> None:
        self.n = self.wins = self.env_steps = self.infra = 0
        self.wall = 0.0
        self.times: dict[str, float] = {}

    def add(self, e: dict[str, Any]) -> None:
        self.n += 1
        self.wins += bool(e.get("success"))
        self.env_steps += int(e.get("env_steps", 0))
        self.infra += int(e.get("infra_failures", 0))
        self.wall += float(e.get("wall_s", 0.0))
        for k, t in (e.get("time_s") or {}).items():
            self.times[k] = self.times.get(k, 0.0) + t

    def summary(self, header: dict[str, Any], rows: dict[int, dict[str, Any]], requested: int) -> dict[str, Any]:
        n = self.n
        return {
            **header,
            "episodes_requested": requested,
            "complete": all(i in rows for i in range(requested)),
            "episodes": [rows[i] for i in sorted(rows)],
            "success_rate": self.wins / n if n else 0.0,
            "successes": self.wins,
            "mean_env_steps": self.env_steps / n if n else 0.0,
            "infra_failures": self.infra,
            "wall_s": round(self.wall, 3),
            "time_s": {k: round(t, 3) for k, t in sorted(self.times.items())},
        }


def open_run_dir(v: Validated, resolved: dict[str, Any], out_dir: Path) -> tuple[RunDir, dict[int, dict[str, Any]]]:
    """Lock ``out_dir`` for this config and read what it holds; raises ConfigError before anything is written."""
    run_dir = RunDir(out_dir, config_hash(resolved))
    return run_dir, run_dir.acquire(resume=v.app.run.resume)


def run_episodes(
    v: Validated,
    resolved: dict[str, Any],
    out_dir: Path,
    *,
    observers: Iterable[Any] = (),
    on_episode: Callable[[dict[str, Any], bool], None] | None = None,
    run_dir: tuple[RunDir, dict[int, dict[str, Any]]] | None = None,
    redact: Iterable[str] = (),
) -> dict[str, Any]:
    """Run ``run.episodes`` episodes into ``out_dir``; return the summary (also written as summary.json).

    Episodes the dir already holds for this config are kept (never dropped, whatever ``run.episodes`` is)
    and not run again. ``run_dir``: a dir already opened with :func:`open_run_dir`; ``redact``: secret
    strings to keep out of traces and summaries.
    """
    rd, rows = run_dir or open_run_dir(v, resolved, out_dir)
    secrets = [s for s in redact if s]
    try:
        header = _scrub(_header(v, rd.chash), secrets)
        requested = v.app.run.episodes
        totals = _Totals()
        for i in sorted(rows):
            totals.add(rows[i])
            if on_episode and i < requested:
                on_episode(rows[i], True)
        rd.start()
        rd.write_summary(lambda: totals.summary(header, rows, requested), force=True)
        todo = [i for i in range(requested) if i not in rows]
        if todo:
            loop, _ = build_loop(v, observers, env=warm_env(v, resolved))
            for i in todo:
                t_cpu = time.process_time()
                row = _one_episode(loop, v, out_dir, i, secrets).to_summary()
                row["cpu_s"] = round(time.process_time() - t_cpu, 4)
                row = _scrub(row, secrets)
                rd.append(row)
                rows[i] = row
                totals.add(row)
                rd.write_summary(lambda: totals.summary(header, rows, requested))
                if on_episode:
                    on_episode(row, False)
        summary = totals.summary(header, rows, requested)
        rd.write_summary(lambda: summary, force=True)
        return summary
    finally:
        rd.release()


def _scrub(data: Any, secrets: list[str]) -> Any:
    """``data`` with every secret string replaced by ``<redacted>`` (through JSON: any depth, any field)."""
    if not secrets:
        return data
    text = json.dumps(data, default=str)
    if not any(s in text for s in secrets):
        return data
    for s in secrets:
        text = text.replace(json.dumps(s)[1:-1], REDACTED)
    return json.loads(text)


#: Envs kept built per process (a sweep worker runs many jobs): key → env.
_WARM: dict[str, Any] = {}
_WARM_MAX = 4


def warm_env(v: Validated, resolved: dict[str, Any]) -> Any:
    """The env for this config's env and task, built once per process and reused across runs (and sweep jobs)."""
    key = json.dumps([resolved.get("env"), resolved.get("task")], sort_keys=True, default=str)
    env = _WARM.pop(key, None)
    if env is not None:
        log.info("reusing the env built in this process for task %s", v.app.task.get("name"))
    else:
        env = _make(ENVS, v, "env", v.task)
        if len(_WARM) >= _WARM_MAX:
            _close(_WARM.pop(next(iter(_WARM))))
    _WARM[key] = env  # most recently used last
    return env


def close_warm_envs() -> None:
    """Close every env :func:`warm_env` keeps (at exit)."""
    while _WARM:
        _close(_WARM.popitem()[1])


def _close(env: Any) -> None:
    try:
        env.close()
    except Exception:
        log.warning("closing an env failed", exc_info=True)


atexit.register(close_warm_envs)


def _one_episode(loop: AgentLoop, v: Validated, out_dir: Path, i: int, secrets: list[str]) -> EpisodeResult:
    trace_cfg = v.app.run.trace
    writer = None
    path = out_dir / "traces" / f"episode_{i:04d}.jsonl"
    if trace_cfg.enabled:
        writer = TraceWriter(path, values=trace_cfg.values, inline_max=trace_cfg.inline_max, redact=secrets)
    explainer = FailureExplainer()
    observers: list[Any] = [explainer, writer] if writer else [explainer]
    if writer and hasattr(loop.env, "state_recorder"):
        observers.append(loop.env.state_recorder(path))  # physics at every chunk boundary, for replay and fork
    try:
        result = loop.run_episode(v.app.seed + i, episode=i, observers=observers)
    finally:
        if writer:
            writer.close()
    result.trace = str(path.relative_to(out_dir)) if writer else None
    result.extra["failure"] = explainer.explain(result.success, result.reason)  # subgoal, code, evidence in words
    return result


def _header(v: Validated, chash: str) -> dict[str, Any]:
    app = v.app
    return {
        "task": app.task.get("name", ""),
        "instruction": app.task.get("instruction", ""),
        "env": app.env.name,
        "scheduler": app.scheduler.name,
        "actor": app.actor.name if app.actor else None,
        "verifier": app.verifier.name if app.verifier else None,
        "planner": app.planner.name if app.planner else None,
        "ablation": app.ablation.get("name", "full"),
        "calibration": app.calibration.get("name"),
        "loop": app.loop.name,
        "seed": app.seed,
        "faults": [f.kind.value for f in app.faults],
        "config_hash": chash,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
