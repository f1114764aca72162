"""Episodes per second at the start and at the end of a long run: the cost of recording an episode stays flat.

    .venv/bin/python benchmarks/summary_throughput.py [--episodes 5000] [--window 50]

One `esk run`-equivalent run (``run_episodes``, the toy world, traces off so that only the run dir's own
bookkeeping grows: the rows file, summary.json) of N episodes into a temp dir; the time of every episode is
taken from the ``on_episode`` callback. Printed: episodes/s over the first and the last ``--window``
episodes (every summary.json write they paid for included), and their ratio (the issue's target: within 10%).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from engine.app.config import compose, validate_config
from engine.app.runner import run_episodes
from engine.plugins import load_all


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=5000)
    parser.add_argument("--window", type=int, default=200, help="episodes per throughput sample")
    args = parser.parse_args()
    load_all()
    resolved = compose(["+experiment=toy", f"run.episodes={args.episodes}", "run.trace.enabled=false"])
    v = validate_config(resolved)
    stamps: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_episodes(v, resolved, Path(tmp), on_episode=lambda row, resumed: stamps.append(time.perf_counter()))
        wall = time.perf_counter() - t0
        size = (Path(tmp) / "summary.json").stat().st_size
    gaps = [b - a for a, b in zip([t0, *stamps], stamps, strict=False)]
    w = args.window
    early, late = gaps[:w], gaps[-w:]  # episodes 1..w and N-w+1..N, summary.json writes included
    e_rate, l_rate = len(early) / sum(early), len(late) / sum(late)
    print(f"== run dir bookkeeping: {args.episodes} toy episodes, traces off, one run ({wall:.1f} s, summary.json {size / 1e6:.1f} MB) ==")
    print(f"episodes/s, episodes 1..{w:<10d}: {e_rate:8.1f}")
    print(f"episodes/s, episodes {args.episodes - w + 1}..{args.episodes:<6d}: {l_rate:8.1f}")
    print(f"late / early                      : {l_rate / e_rate:8.2f}x")
    print(f"mean over the whole run           : {args.episodes / wall:8.1f} episodes/s")


if __name__ == "__main__":
    main()
