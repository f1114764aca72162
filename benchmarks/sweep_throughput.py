"""Sweep throughput with 1 versus 2 joblib workers: the same sweep, run twice in this one session.

    .venv/bin/python benchmarks/sweep_throughput.py [--tasks lift_brick put_box_in_zone] [--seeds 4] [--episodes 5]

Each run is `esk run -m task=… seed=0..S-1 run.episodes=E hydra/launcher=local hydra.launcher.n_jobs=N`
in a fresh sweep dir, timed end to end (process start-up included), then the episodes/s ratio.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ESK = str(Path(sys.executable).parent / "esk")


def sweep(n_jobs: int, tasks: list[str], seeds: int, episodes: int) -> tuple[float, int]:
    """Wall seconds and episodes run for one sweep."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [ESK, "run", "-m", f"task={','.join(tasks)}", f"seed={','.join(str(s * 1000) for s in range(seeds))}", f"run.episodes={episodes}",
               "run.trace.values=false", "hydra/launcher=local", f"hydra.launcher.n_jobs={n_jobs}", f"hydra.sweep.dir={tmp}"]
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, stdin=subprocess.DEVNULL)
        wall = time.perf_counter() - t0
        n = sum(len(json.loads(p.read_text())["episodes"]) for p in Path(tmp).rglob("summary.json"))
    return wall, n


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["lift_brick", "put_box_in_zone"])
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--episodes", type=int, default=5)
    args = parser.parse_args()
    results = {n: sweep(n, args.tasks, args.seeds, args.episodes) for n in (1, 2)}
    for n, (wall, eps) in results.items():
        print(f"n_jobs={n}: {eps} episodes in {wall:6.1f} s = {eps / wall:5.2f} episodes/s")
    (w1, e1), (w2, e2) = results[1], results[2]
    print(f"2 workers / 1 worker throughput: {(e2 / w2) / (e1 / w1):.2f}x")


if __name__ == "__main__":
    main()
