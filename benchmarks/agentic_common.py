"""Shared pieces of the agentic-layer benchmarks: traced runs (resumable) and closed-loop evaluation.

Collection seeds are below 100000, evaluation seeds 100000 and up. Every run dir is what ``esk run`` writes
(``config.yaml``, ``summary.json``, ``traces/``); a rerun skips the episodes a dir already has.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from engine import build_loop, compose, load_all, run_episodes, validate_config

load_all()

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "outputs" / "agentic"
RESULTS = ROOT / "benchmarks" / "results"
DROP_TOY = "faults=[{kind: drop_held, at_chunk: 3, probability: 0.5}]"
NAN_TOY = "faults=[{kind: nan_chunk, probability: 0.2, times: 2}]"
DROP_DMC = "faults=[{kind: drop_held, on_verb: lift, chunk_on_subgoal: 1, probability: 0.5}]"


def task_overrides(task: str) -> list[str]:
    """The base overrides of a task (the toy world needs its experiment preset)."""
    return ["+experiment=toy", f"task={task}"] if task.startswith("toy") else [f"task={task}"]


def run_into(out: Path, overrides: list[str]) -> dict[str, Any]:
    """A traced run (as ``esk run``), resumed when the dir has some of its episodes; returns the summary."""
    from omegaconf import OmegaConf

    resolved = compose([*overrides, "run.progress=false"])
    out.mkdir(parents=True, exist_ok=True)
    (out / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(resolved)), encoding="utf-8")
    return run_episodes(validate_config(resolved), resolved, out)


def collect_task(task: str, root: Path, sizes: dict[str, int]) -> dict[str, Path]:
    """Training runs (clean, dropped objects, corrupted chunks, random scheduler) and an evaluation run (seeds 100000+)."""
    base = task_overrides(task)
    drop = DROP_TOY if task.startswith("toy") else DROP_DMC
    plans = {
        "clean": [*base, "seed=0"],
        "drop": [*base, "seed=1000", drop],
        "nan": [*base, "seed=2000", NAN_TOY],
        "random": [*base, "seed=3000", "scheduler=random", "loop.budgets.steps=200"],
        "eval": [*base, "seed=100000", drop],
    }
    out = {}
    for name, overrides in plans.items():
        if sizes.get(name, 0) <= 0:
            continue
        t0 = time.perf_counter()
        s = run_into(root / task / name, [*overrides, f"run.episodes={sizes[name]}"])
        print(
            f"  {task}/{name}: {len(s['episodes'])} episodes, success {s['success_rate']:.2f} ({time.perf_counter() - t0:.0f}s)", flush=True
        )
        out[name] = root / task / name
    return out


def closed_loop(overrides: list[str], seeds: list[int], scheduler: Any = None) -> dict[str, Any]:
    """Episodes of the config on ``seeds`` (optionally with a scheduler object): success, blocked by code, steps, wall."""
    from learning.agentic.grpo import BlockCounter

    v = validate_config(compose(list(overrides)))
    loop, comps = build_loop(v)
    if scheduler is not None:
        loop.scheduler = scheduler
    codes: Counter[str] = Counter()
    wins, steps, decisions, t0 = 0, [], 0, time.perf_counter()
    try:
        for i, s in enumerate(seeds):
            counter = BlockCounter()
            r = loop.run_episode(s, episode=i, observers=[counter])
            wins += bool(r.success)
            steps.append(r.env_steps)
            codes.update(counter.codes)
            decisions += r.to_summary().get("decisions", 0) or 0
    finally:
        comps.env.close()
    blocked = sum(codes.values())
    return {
        "episodes": len(seeds),
        "success": wins / max(len(seeds), 1),
        "blocked": blocked,
        "blocked_codes": dict(codes),
        "mean_env_steps": sum(steps) / max(len(steps), 1),
        "decisions": decisions,
        "invalid_rate": blocked / decisions if decisions else None,
        "wall_s": round(time.perf_counter() - t0, 1),
    }


def write_json(path: Path, data: Any) -> None:
    """Atomic JSON write."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, path)
