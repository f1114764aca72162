"""``esk collect``: run the loop with the expert and record what the actor was given and what ran.

With ``collect.teacher=expert`` the run's actor (a learned one) drives and the teacher labels the states it
reaches (DAgger, :mod:`learning.dagger`): each chunk executed is the teacher's with probability
``collect.teacher_share``, and only those frames are labels.

Same config and overrides as ``esk run`` (``-m`` sweeps over tasks and seeds run on any Hydra launcher).
The run dir holds what ``esk run`` writes (``summary.json``, ``config.yaml``, ``traces/``) plus
``recordings/episode_NNNN.npz``: every live ``ActRequest`` (without the privileged ``world``), the chunk
it got, and one frame per executed step. ``esk dataset build RUN_DIR... out=DIR`` turns run dirs into a
dataset. A rerun in the same dir skips the episodes already recorded.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Any

import hydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from engine import TraceWriter, build_loop, load_all, validate_config
from engine.app.cli import CONFIG
from learning.dagger import TeacherMix, collect_spec, teacher_for
from learning.record import Recorder, RecordingActor, RecordingEnv

RECORDINGS = "recordings"


def recording_path(run_dir: Path, episode: int) -> Path:
    """Where episode ``episode``'s recording lives."""
    return run_dir / RECORDINGS / f"episode_{episode:04d}.npz"


def collect(v: Any, resolved: dict[str, Any], out: Path, *, log: Any = print) -> dict[str, Any]:
    """Run ``run.episodes`` recorded episodes from seed ``seed`` into ``out``; return the summary."""
    app = v.app
    spec = collect_spec(resolved)
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(resolved)), encoding="utf-8")
    summary_path = out / "summary.json"
    rows: dict[int, dict[str, Any]] = {}
    if summary_path.exists():
        try:
            rows = {int(r["episode"]): r for r in json.loads(summary_path.read_text(encoding="utf-8")).get("episodes", [])}
        except (OSError, ValueError, KeyError):
            rows = {}
    rows = {i: r for i, r in rows.items() if recording_path(out, i).exists()}
    todo = [i for i in range(app.run.episodes) if i not in rows]
    header = {
        "task": app.task.get("name", ""),
        "instruction": app.task.get("instruction", ""),
        "actor": app.actor.name if app.actor else None,
        "ablation": app.ablation.get("name", "full"),
        "loop": app.loop.name,
        "seed": app.seed,
        "collect": True,
        "teacher": spec.teacher,
        "teacher_share": spec.teacher_share if spec.teacher else None,
    }
    if todo:
        loop, c = build_loop(v)
        recorder = Recorder()
        # innermost: the env records what was executed, the actor what it was asked (wrappers keep ``.inner``)
        loop.env.inner = RecordingEnv(loop.env.inner, recorder)
        actor = loop.components.get("actor")
        mix = None
        teacher = teacher_for(spec, c.env)
        if actor is not None:
            if teacher is not None:
                mix = actor.inner = TeacherMix(actor.inner, teacher, spec.teacher_share)
            actor.inner = RecordingActor(actor.inner, recorder, c.env)
        try:
            for i in todo:
                t0 = time.perf_counter()
                seed = app.seed + i
                if mix is not None:
                    mix.start(seed)
                trace = out / "traces" / f"episode_{i:04d}.jsonl"
                writer = (
                    TraceWriter(trace, values=app.run.trace.values, inline_max=app.run.trace.inline_max) if app.run.trace.enabled else None
                )
                try:
                    result = loop.run_episode(seed, episode=i, observers=[writer] if writer else [])
                finally:
                    if writer:
                        writer.close()
                result.trace = str(trace.relative_to(out)) if writer else None
                row = result.to_summary()
                meta = {
                    "episode": i,
                    "seed": seed,
                    "task": header["task"],
                    "success": bool(row["success"]),
                    "reason": row.get("reason"),
                    "env_steps": row["env_steps"],
                    "recoveries": row["recoveries"],
                    "agent_failures": row.get("agent_failures", 0),
                    "infra_failures": row["infra_failures"],
                    "blocked": row["blocked"],
                    "action_spec": _spec(c.env.action_spec),
                    "entity_kinds": dict(c.env.entities()),  # the task's names and kinds (which are remembered)
                    "teacher": header["teacher"],  # the labels are this teacher's on the actor's states (DAgger), or None
                }
                recorder.episode.save(recording_path(out, i), meta)
                rows[i] = row
                _write_summary(summary_path, header, rows, app.run.episodes)
                log(
                    f"episode {i} seed {seed}: {'success' if row['success'] else 'failure'}, {row['env_steps']} steps, "
                    f"{len(recorder.episode.requests)} requests, {time.perf_counter() - t0:.1f}s"
                )
        finally:
            c.env.close()
    return _write_summary(summary_path, header, rows, app.run.episodes)


def _spec(spec: Any) -> dict[str, Any]:
    return {
        "shape": list(spec.shape),
        "minimum": [float(x) for x in spec.minimum],
        "maximum": [float(x) for x in spec.maximum],
        "names": list(spec.names),
    }


def _write_summary(path: Path, header: dict[str, Any], rows: dict[int, dict[str, Any]], requested: int) -> dict[str, Any]:
    eps = [rows[i] for i in sorted(rows)]
    n = len(eps)
    summary = {
        **header,
        "episodes_requested": requested,
        "complete": n >= requested,
        "episodes": eps,
        "success_rate": sum(bool(e["success"]) for e in eps) / n if n else 0.0,
        "successes": sum(bool(e["success"]) for e in eps),
    }
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(summary, indent=2, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, path)
    return summary


@hydra.main(**CONFIG)
def collect_app(cfg: DictConfig) -> float:
    """``esk collect``."""
    load_all()
    resolved = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(resolved, dict)
    v = validate_config(resolved)
    out = Path(HydraConfig.get().runtime.output_dir)
    print(f"esk collect: task {v.app.task.get('name')}, {v.app.run.episodes} episode(s) from seed {v.app.seed} → {out}", flush=True)
    summary = collect(v, resolved, out, log=lambda m: print(m, flush=True))
    print(f"collected {len(summary['episodes'])} episodes, success {summary['success_rate']:.2f} → {out / RECORDINGS}", flush=True)
    return float(summary["success_rate"])
