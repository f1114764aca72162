"""Success by kind of scene on the place tasks: where the brick lies against its neighbour decides the grasp.

    .venv/bin/python benchmarks/learning_scene_classes.py --task place_brick --start 6000 --seeds 50 \
        [--checkpoint CKPT] [--override KEY=VALUE ...]   # without a checkpoint: the scripted expert, the default loop

Each seed's scene is classed from the expert's grasp planner at reset (privileged state, read by this script only,
never given to an actor): *plain* (an upright grasp fits), *tilted* (only a grasp leaning away from the neighbour
fits), *drag* (no grasp fits: the expert first drags the brick clear with its closed hand). Then the episode runs
with the learned actor in the suite's calibrated loop (``skip4_tol_wide``) or with the expert, and success is
counted per class.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections import defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from benchmarks.learning_eval import VARIANTS
from engine.app.config import compose, validate_config
from engine.app.runner import build_loop
from engine.plugins import load_all


def scene_class(world: object, obj: str) -> str:
    """plain, tilted or drag, from the expert's grasp for ``obj`` in ``world``."""
    from policies.grasping import grasp_pose

    pose = grasp_pose(world, obj)
    if not pose.feasible:
        return "drag"
    return "tilted" if pose.tilt > 1e-6 else "plain"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="place_brick")
    parser.add_argument("--object", default="brick", help="the entity the grasp is for")
    parser.add_argument("--start", type=int, default=6000)
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--checkpoint", default=None, help="a learned actor (default: the scripted expert)")
    parser.add_argument("--override", nargs="*", default=[], help="extra config overrides (after the calibrated loop's)")
    args = parser.parse_args()
    load_all()
    actor = ["actor=learned", f"actor.checkpoint={args.checkpoint}", *VARIANTS["skip4_tol_wide"]] if args.checkpoint else []
    loop, comps = build_loop(validate_config(compose([f"task={args.task}", *actor, *args.override])))
    env = comps.env
    table: dict[str, list[int]] = defaultdict(lambda: [0, 0])
    try:
        for seed in range(args.start, args.start + args.seeds):
            env.reset(seed)
            cls = scene_class(env.world(), args.object)
            result = loop.run_episode(seed)
            table[cls][0] += int(result.success)
            table[cls][1] += 1
    finally:
        env.close()
    who = args.checkpoint or "scripted expert"
    print(f"== {args.task}, seeds {args.start}-{args.start + args.seeds - 1}, {who} ==")
    for cls in ("plain", "tilted", "drag"):
        won, n = table.get(cls, [0, 0])
        print(f"{cls:7s} {won:3d}/{n:<3d}" + (f" ({100 * won / n:.0f}%)" if n else ""))


if __name__ == "__main__":
    main()
