"""What saving the physics state at every chunk boundary costs, and how fast ``esk replay`` re-executes.

    .venv/bin/python benchmarks/replay_fork.py [--task put_box_in_zone] [--episodes 5] [--repeats 2000]

Prints: state size (float64 values, bytes per chunk), the median time to save one state (``env.state()`` plus
the append to ``<trace>.states``) over ``--repeats`` saves, the sidecar bytes per episode, and the in-process
replay wall time per episode (env build included) next to the recorded episode's own wall time (same machine, one run).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ESK = str(Path(sys.executable).with_name("esk"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="put_box_in_zone")
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=2000)
    args = parser.parse_args()

    from envs import make_env
    from envs.states_file import StateRecorder

    out = Path(tempfile.mkdtemp(prefix="replay_bench_"))
    env = make_env(args.task)
    env.reset(0)
    recorder = StateRecorder(env, out / "probe.jsonl")
    recorder._open()
    times = []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        recorder._write(0)
        times.append(time.perf_counter() - t0)
    recorder.close()
    size = env.state().physics.size
    env.close()
    print(
        f"task {args.task}: state = {size} float64 ({8 * size} bytes per chunk); save median {1e6 * statistics.median(times):.1f} µs over {args.repeats}"
    )

    run = out / "run"
    subprocess.run(
        [ESK, "run", f"task={args.task}", f"run.episodes={args.episodes}", f"hydra.run.dir={run}"], check=True, capture_output=True
    )
    summary = json.loads((run / "summary.json").read_text())
    from engine.app.replay import replay

    for row in summary["episodes"]:
        trace = run / row["trace"]
        states = trace.with_name(trace.stem + ".states").stat().st_size
        t0 = time.perf_counter()
        result = replay(trace)
        wall = time.perf_counter() - t0
        verdict = "identical" if result["identical"] and result.get("outcome_matches") else "DIFFERENT"
        print(
            f"seed {row['seed']}: {row['chunks']} chunks, states sidecar {states} bytes; episode {row['wall_s']:.2f} s, replay {wall:.2f} s (in-process, env build included) — {verdict}"
        )


if __name__ == "__main__":
    main()
