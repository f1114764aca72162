"""Build components from a validated config and run episodes into a run dir (summary.json + traces).

Run dir layout::

    summary.json            task, per-episode rows, success_rate, ... (rewritten after every episode)
    config.yaml             the resolved config
    traces/episode_0000.jsonl (+ episode_0000.arrays/ for large arrays)

Episode ``i`` uses seed ``seed + i``. A rerun in the same dir with the same config skips the episodes
``summary.json`` already holds (``run.resume``), so an interrupted run or sweep never loses or double-counts one.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from engine.app.config import Validated
from engine.record.trace import TraceWriter
from engine.registry import ACTORS, ENVS, PLANNERS, SCHEDULERS, VERIFIERS, Registry
from engine.report.explain import FailureExplainer
from engine.runtime.faults import FaultInjector, with_faults
from engine.runtime.loop import AgentLoop, EpisodeResult
from engine.runtime.wrappers import Timed, TimedEnv

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

SUMMARY = "summary.json"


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


def build_components(v: Validated) -> Components:
    """Instantiate env, scheduler, actor, verifier and planner from their registries."""
    env = _make(ENVS, v, "env", v.task)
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


def build_loop(v: Validated, observers: Iterable[Any] = ()) -> tuple[AgentLoop, Components]:
    """An AgentLoop wired to freshly built components, wrapped for fault injection and timing."""
    c = build_components(v)
    actor, env = c.actor, c.env
    action_spec = getattr(actor, "action_spec", None) or env.action_spec
    if v.app.faults:
        actor, env, c.faults = with_faults(actor, env, list(v.app.faults), v.app.seed)
    timers: Counter[str] = Counter()
    timed = {k: Timed(x, timers, k) if x is not None else None for k, x in (("actor", actor), ("verifier", c.verifier), ("planner", c.planner))}
    loop = AgentLoop(v.compiled, TimedEnv(env, timers, "env"), c.scheduler, observers=list(observers), strict=v.app.run.strict, timers=timers, action_spec=action_spec, **timed)
    if c.faults is not None:
        c.faults.on_fire = loop.note_fault
    return loop, c


def config_hash(resolved: dict[str, Any]) -> str:
    """Hash of what determines the episodes' outcomes (not how many, nor how they are displayed)."""
    relevant = {k: v for k, v in resolved.items() if k not in ("run", "graph", "report", "hydra")}
    relevant["trace"] = resolved.get("run", {}).get("trace")
    return hashlib.sha256(json.dumps(relevant, sort_keys=True, default=str).encode()).hexdigest()[:16]


def load_summary(out_dir: Path) -> dict[str, Any] | None:
    """The summary.json of a run dir, or None if absent or unreadable."""
    path = out_dir / SUMMARY
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return None


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, path)  # atomic: a reader never sees half a summary


def _aggregate(header: dict[str, Any], episodes: list[dict[str, Any]], requested: int) -> dict[str, Any]:
    n = len(episodes)
    wins = sum(bool(e["success"]) for e in episodes)
    times: dict[str, float] = {}
    for e in episodes:
        for k, t in e.get("time_s", {}).items():
            times[k] = times.get(k, 0.0) + t
    return {
        **header,
        "episodes_requested": requested,
        "complete": n >= requested,
        "episodes": sorted(episodes, key=lambda e: e["episode"]),
        "success_rate": wins / n if n else 0.0,
        "successes": wins,
        "mean_env_steps": sum(e["env_steps"] for e in episodes) / n if n else 0.0,
        "infra_failures": sum(e["infra_failures"] for e in episodes),
        "wall_s": round(sum(e["wall_s"] for e in episodes), 3),
        "time_s": {k: round(t, 3) for k, t in sorted(times.items())},
    }


def run_episodes(v: Validated, resolved: dict[str, Any], out_dir: Path, *, observers: Iterable[Any] = (), on_episode: Callable[[dict[str, Any], bool], None] | None = None) -> dict[str, Any]:
    """Run ``run.episodes`` episodes into ``out_dir``; return the summary (also written as summary.json)."""
    app = v.app
    out_dir.mkdir(parents=True, exist_ok=True)
    chash = config_hash(resolved)
    previous = load_summary(out_dir) if app.run.resume else None
    done = {e["episode"]: e for e in previous["episodes"]} if previous and previous.get("config_hash") == chash else {}
    header = _header(v, chash)
    requested = app.run.episodes
    episodes = [done[i] for i in sorted(done) if i < requested]
    for row in episodes:
        if on_episode:
            on_episode(row, True)
    todo = [i for i in range(requested) if i not in done]
    if not todo:
        summary = _aggregate(header, episodes, requested)
        _write_json(out_dir / SUMMARY, summary)
        return summary
    loop, components = build_loop(v, observers)
    try:
        for i in todo:
            row = _one_episode(loop, v, out_dir, i).to_summary()
            episodes.append(row)
            _write_json(out_dir / SUMMARY, _aggregate(header, episodes, requested))
            if on_episode:
                on_episode(row, False)
    finally:
        components.env.close()
    return _aggregate(header, episodes, requested)


def _one_episode(loop: AgentLoop, v: Validated, out_dir: Path, i: int) -> EpisodeResult:
    trace_cfg = v.app.run.trace
    writer = None
    path = out_dir / "traces" / f"episode_{i:04d}.jsonl"
    if trace_cfg.enabled:
        writer = TraceWriter(path, values=trace_cfg.values, inline_max=trace_cfg.inline_max)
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
        "loop": app.loop.name,
        "seed": app.seed,
        "faults": [f.kind.value for f in app.faults],
        "config_hash": chash,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
