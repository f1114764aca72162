"""Scripted-expert success per task with the full agent loop, chunks per subgoal verb, episodes per second.

    .venv/bin/python benchmarks/world_expert.py [--tasks lift_brick place_brick] [--seeds 50] [--vision]

Each episode is the real default loop (rule scheduler, scripted expert, oracle verifier, template
planner, traces not written) on seeds 0..N-1 — what `esk run task=T run.episodes=N` does. Success is the
task's terminal evaluator. Printed per task: success, median env steps, median chunks per subgoal verb
(chunks a subgoal took until the verifier advanced it), episodes/s on one core, and bare stepping speed
of the same env for reference.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from engine.app.config import compose, validate_config
from engine.app.runner import build_loop
from engine.plugins import load_all
from engine.runtime.events import ArtifactWritten, Event
from envs.tasks import task_names


class ChunksPerVerb:
    """Observer: chunks each subgoal took until it was advanced (or finished)."""

    def __init__(self) -> None:
        self.by_verb: dict[str, list[int]] = defaultdict(list)

    def on_event(self, ev: Event) -> None:
        if isinstance(ev, ArtifactWritten) and ev.kind == "verification" and ev.summary["route"] in ("advance", "finish"):
            self.by_verb[ev.summary["text"].split()[0]].append(ev.summary["chunks"])


def bare_steps_per_s(env: Any, steps: int = 300) -> float:
    """Stepping speed of the same env with random actions."""
    rng = np.random.default_rng(0)
    env.reset(0)
    actions = rng.uniform(env.action_spec.minimum, env.action_spec.maximum, size=(steps, env.action_spec.dim))
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    return steps / (time.perf_counter() - t0)


def bench_task(name: str, seeds: int, vision: bool, horizon: int) -> dict[str, Any]:
    """Run ``seeds`` episodes of ``name`` through the full loop."""
    overrides = [f"task={name}", f"actor.horizon={horizon}"] + (["env.vision=true"] if vision else [])
    loop, c = build_loop(validate_config(compose(overrides)))
    bare = bare_steps_per_s(c.env)
    chunks = ChunksPerVerb()
    rows = []
    t0 = time.perf_counter()
    for seed in range(seeds):
        r = loop.run_episode(seed, observers=[chunks])
        rows.append((seed, r.success, r.env_steps, r.reason))
    wall = time.perf_counter() - t0
    c.env.close()
    return {
        "task": name,
        "success": sum(s for _, s, _, _ in rows) / seeds,
        "median_steps": statistics.median(st for _, _, st, _ in rows),
        "chunks": {v: statistics.median(n) for v, n in sorted(chunks.by_verb.items())},
        "eps_per_s": seeds / wall,
        "bare_steps_per_s": bare,
        "failed": [(seed, reason) for seed, s, _, reason in rows if not s][:6],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="*", default=None, help="task names (default: every dm_control task in conf/task)")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--horizon", type=int, default=16)
    parser.add_argument("--vision", action="store_true", help="observations include 84x84 front_close images")
    args = parser.parse_args(argv)
    load_all()
    print(f"== scripted expert, full loop, seeds 0..{args.seeds - 1}, H={args.horizon}, {'vision' if args.vision else 'features'} ==")
    for name in args.tasks or task_names():
        row = bench_task(name, args.seeds, args.vision, args.horizon)
        print(
            f"{row['task']:18s} success {100 * row['success']:5.1f}%  median steps {row['median_steps']:4.0f}  "
            f"{row['eps_per_s']:5.2f} episodes/s (bare stepping {row['bare_steps_per_s']:.0f} steps/s)  chunks {row['chunks']}"
            + (f"  failed {row['failed']}" if row["failed"] else ""),
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
