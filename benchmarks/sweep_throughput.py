"""Sweep throughput with 1 versus 2 joblib workers: the same sweep, interleaved and repeated in one session.

    .venv/bin/python benchmarks/sweep_throughput.py [--tasks lift_brick put_box_in_zone] [--seeds 4] [--episodes 5] [--repeats 2]

Each run is `esk run -m task=… seed=0,1000,… run.episodes=E hydra/launcher=local hydra.launcher.n_jobs=N`
in a fresh sweep dir, timed end to end (process start-up included). A job is one sweep point: a batch of
E seeds run on one env, and a worker keeps its envs built across the jobs it runs (``runner.warm_env``).
Printed per variant (medians over the repeats, variants alternating order): wall time, episodes/s,
CPU seconds per episode of the whole process tree (``RUSAGE_CHILDREN``) and inside episodes (the rows'
``cpu_s``), and the 2-worker / 1-worker throughput ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ESK = str(Path(sys.executable).parent / "esk")


def sweep(n_jobs: int, tasks: list[str], seeds: int, episodes: int) -> dict[str, float]:
    """Wall seconds, episodes run and CPU seconds (process tree, inside episodes) for one sweep."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            ESK,
            "run",
            "-m",
            f"task={','.join(tasks)}",
            f"seed={','.join(str(s * 1000) for s in range(seeds))}",
            f"run.episodes={episodes}",
            "run.trace.values=false",
            "hydra/launcher=local",
            f"hydra.launcher.n_jobs={n_jobs}",
            f"hydra.sweep.dir={tmp}",
        ]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, stdin=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        rows = [e for p in Path(tmp).rglob("summary.json") for e in json.loads(p.read_text())["episodes"]]
    tree_cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall": wall, "episodes": len(rows), "tree_cpu": tree_cpu, "episode_cpu": sum(e.get("cpu_s", 0.0) for e in rows)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["lift_brick", "put_box_in_zone"])
    parser.add_argument("--seeds", type=int, default=4, help="sweep points per task (each a batch of --episodes seeds)")
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    results: dict[int, list[dict[str, float]]] = {1: [], 2: []}
    for r in range(args.repeats):
        for n in (1, 2) if r % 2 == 0 else (2, 1):
            results[n].append(sweep(n, args.tasks, args.seeds, args.episodes))
    print(
        f"== sweep throughput: {len(args.tasks)} tasks x {args.seeds} points x {args.episodes} episodes, {os.cpu_count()} cores, medians of {args.repeats} =="
    )
    rate = {}
    for n, runs in results.items():
        med = {k: statistics.median(x[k] for x in runs) for k in runs[0]}
        rate[n] = med["episodes"] / med["wall"]
        print(
            f"n_jobs={n}: {med['episodes']:.0f} episodes in {med['wall']:6.1f} s = {rate[n]:5.2f} episodes/s; "
            f"CPU s/episode: {med['tree_cpu'] / med['episodes']:.3f} (all processes), {med['episode_cpu'] / med['episodes']:.3f} (inside episodes)"
        )
    print(f"2 workers / 1 worker throughput: {rate[2] / rate[1]:.2f}x")


if __name__ == "__main__":
    main()
