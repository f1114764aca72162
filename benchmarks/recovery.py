"""Success under injected perturbations with recovery on versus recovery disabled, side by side.

    .venv/bin/python benchmarks/recovery.py [--tasks put_box_in_zone return_box] [--seeds 20]

Every episode gets the same fault: the held object is knocked out of the hand during the first chunk of
the first `carry` subgoal (`faults=[{kind: drop_held, on_verb: carry}]`). *on* is the default loop (the
oracle reports `object_dropped`, recovery inserts approach…lift again); *off* maps `object_dropped` to
`abort` (`loop.skills.recover.params.strategies.object_dropped=abort`). Same seeds, same actor.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from engine.app.config import compose, validate_config
from engine.app.runner import build_loop
from engine.plugins import load_all

DROP = "faults=[{kind: drop_held, on_verb: carry}]"
OFF = "loop.skills.recover.params.strategies.object_dropped=abort"
TASKS = ["put_box_in_zone", "stack_two_boxes", "box_in_bin", "return_box", "cued_zone", "sort_by_color", "place_brick"]


def success(task: str, seeds: int, extra: list[str]) -> tuple[float, int]:
    """Success rate and faults fired over ``seeds`` episodes."""
    loop, c = build_loop(validate_config(compose([f"task={task}", DROP, *extra])))
    wins = fired = 0
    for seed in range(seeds):
        r = loop.run_episode(seed)
        wins += r.success
        fired += r.stats["faults"].get("drop_held", 0)
    c.env.close()
    return wins / seeds, fired


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=TASKS)
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    load_all()
    print(f"== drop the held object during carry; seeds 0..{args.seeds - 1} ==")
    print(f"{'task':18s} {'recovery on':>12s} {'recovery off':>13s} {'drops':>6s}")
    on_all, off_all = [], []
    for task in args.tasks:
        on, fired = success(task, args.seeds, [])
        off, _ = success(task, args.seeds, [OFF])
        on_all.append(on)
        off_all.append(off)
        print(f"{task:18s} {100 * on:11.0f}% {100 * off:12.0f}% {fired:6d}", flush=True)
    print(f"{'macro avg.':18s} {100 * sum(on_all) / len(on_all):11.1f}% {100 * sum(off_all) / len(off_all):12.1f}%")


if __name__ == "__main__":
    main()
