"""Episodes per second at the start and at the end of a long run: the cost of recording an episode stays flat.

    .venv/bin/python benchmarks/summary_throughput.py [--episodes 5000] [--window 50]

One `esk run`-equivalent run (``run_episodes``, the toy world, traces off so that only the run dir's own
bookkeeping grows: the rows file, summary.json) of N episodes into a temp dir; the time of every episode is
taken from the ``on_episode`` callback. Printed: episodes/s over the first and the last ``--window``
episodes (every summary.json write they paid for included), and their ratio (the issue's target: within 10%), by the wall clock and per CPU second (steadier on a busy machine).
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
    parser.add_argument(
        "--rewrite-every-episode",
        action="store_true",
        help="the previous behaviour, for comparison: summary.json rewritten whole after every episode",
    )
    args = parser.parse_args()
    load_all()
    if args.rewrite_every_episode:
        from engine.app.rundir import RunDir

        write = RunDir.write_summary
        RunDir.write_summary = lambda self, summary, force=False: write(self, summary, force=True)  # type: ignore[method-assign]
    resolved = compose(["+experiment=toy", f"run.episodes={args.episodes}", "run.trace.enabled=false"])
    v = validate_config(resolved)
    stamps: list[float] = []
    cpu: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), time.process_time()
        run_episodes(
            v, resolved, Path(tmp), on_episode=lambda row, resumed: (stamps.append(time.perf_counter()), cpu.append(time.process_time()))
        )
        wall = time.perf_counter() - t0
        size = (Path(tmp) / "summary.json").stat().st_size
    w = args.window
    rates = {}
    for name, start, marks in (("wall", t0, stamps), ("CPU", c0, cpu)):
        gaps = [b - a for a, b in zip([start, *marks], marks, strict=False)]
        early, late = gaps[:w], gaps[-w:]  # episodes 1..w and N-w+1..N, summary.json writes included
        rates[name] = (len(early) / sum(early), len(late) / sum(late))
    mode = "summary.json rewritten every episode" if args.rewrite_every_episode else "rows appended, summary.json throttled"
    print(
        f"== run dir bookkeeping ({mode}): {args.episodes} toy episodes, traces off, one run ({wall:.1f} s, summary.json {size / 1e6:.1f} MB) =="
    )
    print(f"{'':34s}{'wall':>9s}{'per CPU s':>11s}")
    print(f"episodes/s, episodes 1..{w:<10d}{rates['wall'][0]:9.1f}{rates['CPU'][0]:11.1f}")
    print(f"episodes/s, episodes {args.episodes - w + 1}..{args.episodes:<13d}{rates['wall'][1]:9.1f}{rates['CPU'][1]:11.1f}")
    print(f"late / early{'':22s}{rates['wall'][1] / rates['wall'][0]:8.2f}x{rates['CPU'][1] / rates['CPU'][0]:10.2f}x")
    print(f"mean over the whole run           : {args.episodes / wall:8.1f} episodes/s")


if __name__ == "__main__":
    main()
