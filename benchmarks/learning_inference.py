"""Inference cost of the learned actor per chunk: the median of many ``act`` calls on live requests (one torch thread).

    .venv/bin/python benchmarks/learning_inference.py --checkpoint DIR/checkpoint [--task lift_brick] [--calls 300]

The requests are the ones the loop really makes: one episode runs with the actor and every request is kept,
then ``act`` is timed on each of them again (features, the network, de-normalization, clipping).
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from engine import build_loop, compose, load_all, validate_config


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--task", default="lift_brick")
    p.add_argument("--calls", type=int, default=300)
    args = p.parse_args()
    load_all()
    v = validate_config(compose([f"task={args.task}", "actor=learned", f"actor.checkpoint={args.checkpoint}"]))
    loop, comps = build_loop(v)
    actor = comps.actor
    seen = []
    inner_act = actor.act
    actor.act = lambda request: (seen.append(request), inner_act(request))[1]
    loop.run_episode(100000)
    comps.env.close()
    actor.act = inner_act
    times = []
    for i in range(args.calls):
        t0 = time.perf_counter()
        actor.act(seen[i % len(seen)])
        times.append(time.perf_counter() - t0)
    params = sum(t.numel() for t in actor.net.parameters())
    print(
        f"learned actor ({params} parameters): {1000 * statistics.median(times):.2f} ms median per chunk "
        f"(p90 {1000 * sorted(times)[int(0.9 * len(times))]:.2f} ms) over {args.calls} calls on {len(seen)} live requests of {args.task}"
    )


if __name__ == "__main__":
    main()
