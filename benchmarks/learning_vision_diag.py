"""Where the vision actor's hand ends up, and how well it sees the object: per subgoal, through the unchanged loop.

    nice -n 10 .venv/bin/python benchmarks/learning_vision_diag.py --checkpoint DIR/checkpoint \
        --task lift_brick --seeds 10 --start 100000 --out benchmarks/results/learning_vision_diag.md

Episodes run as ``esk run actor=learned actor.checkpoint=DIR env.vision=true env.image_size=…`` runs them. At every
request the actor answers, this script (not the actor: it never sees a pose) reads the true pose of the subgoal's
object from ``env.world()`` and compares it with the hand and with the actor's own auxiliary estimate. Reported per
subgoal: the true xy offset hand→object and yaw offset (grasp axis, π-periodic) at the *last* request of each
subgoal visit (what the verifier then judges), and the median error of the actor's pose estimate over all requests.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from engine import build_loop, compose, load_all, validate_config


def _yaw_err(a: np.ndarray, b: np.ndarray) -> float:
    """|a − b| of two (sin 2θ, cos 2θ) pairs as an angle θ (π-periodic), radians."""
    return float(abs(np.angle(np.exp(1j * (np.arctan2(a[0], a[1]) - np.arctan2(b[0], b[1]))))) / 2)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--task", default="lift_brick")
    p.add_argument("--seeds", type=int, default=10)
    p.add_argument("--start", type=int, default=100000)
    p.add_argument("--override", nargs="*", default=[])
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args()
    import torch

    from learning import features as F
    from learning import vision as V

    load_all()
    cfg = json.loads((Path(args.checkpoint) / "config.json").read_text())
    size = cfg["image_shape"][0]
    overrides = [f"task={args.task}", "actor=learned", f"actor.checkpoint={args.checkpoint}", "env.vision=true", f"env.image_size={size}"]
    loop, comps = build_loop(validate_config(compose([*overrides, *args.override])))
    actor, env = comps.actor, comps.env
    rows: list[dict[str, Any]] = []
    inner_act = actor.act

    def spy(request: Any) -> Any:
        if hasattr(actor, "perception"):  # learner=vision_policy: its perception's estimate
            pos, yaw, _, _ = actor.estimate(request)
            est = V.aux_targets(pos, yaw)[0]
        else:
            images, x, sub, task = actor.inputs(request)
            with torch.no_grad():
                _, aux = actor.net(torch.from_numpy(images), torch.from_numpy(x), torch.from_numpy(sub), torch.from_numpy(task))
            est = aux[0].numpy() * actor.norm["x_std"] + actor.norm["x_mean"]
        obj, _ = F.roles(request.subgoal.text, [s.text for s in request.plan], request.subgoal_index)
        body = env.world().objects.get(obj)
        if body is not None:
            o = request.observation
            true = V.aux_targets(body.pos, [body.yaw])[0]
            rel = np.asarray(body.pos) - np.asarray(o["jaco_arm/jaco_hand/pinch_site_pos"]).reshape(3)
            dyaw = body.yaw - float(V.hand_yaw(o["jaco_arm/jaco_hand/pinch_site_rmat"])[0])
            rows.append(
                {
                    "episode": episode[0],
                    "subgoal": request.subgoal.text,
                    "index": request.subgoal_index,
                    "offset_mm": 1000 * float(np.linalg.norm(rel[:2])),
                    "yaw_rad": _yaw_err(np.array([np.sin(2 * dyaw), np.cos(2 * dyaw)]), np.array([0.0, 1.0])),
                    "est_err_mm": 1000 * float(np.linalg.norm(est[:2] - true[:2])),
                    "est_yaw_err_rad": _yaw_err(est[3:5], true[3:5]),
                }
            )
        return inner_act(request)

    actor.act = spy
    episode = [0]
    outcomes = []
    try:
        for seed in range(args.start, args.start + args.seeds):
            episode[0] = seed
            outcomes.append(bool(loop.run_episode(seed, episode=seed - args.start).to_summary()["success"]))
    finally:
        env.close()
    write(rows, outcomes, args)


def write(rows: list[dict[str, Any]], outcomes: list[bool], args: argparse.Namespace) -> None:
    """Markdown table + JSON next to it."""
    last: dict[tuple[int, int], dict[str, Any]] = {}
    for r in rows:
        last[(r["episode"], r["index"])] = r  # the last request of each subgoal visit
    lines = [
        f"# Vision actor: offsets at the end of each subgoal ({args.task}, seeds {args.start}–{args.start + args.seeds - 1})",
        "",
        f"checkpoint `{args.checkpoint}`; {sum(outcomes)}/{len(outcomes)} episodes succeeded in this run.",
        "",
        f"`{' '.join(sys.argv)}`",
        "",
        (
            "| subgoal | visits | true xy offset hand→object at its last chunk, median / p90 (mm) | yaw offset, median (rad) "
            "| actor's pose estimate error over all its requests: xy median (mm), yaw median (rad) |"
        ),
        "|---|---:|---:|---:|---:|",
    ]
    for sub in dict.fromkeys(r["subgoal"] for r in rows):
        ends = [r for r in last.values() if r["subgoal"] == sub]
        every = [r for r in rows if r["subgoal"] == sub]
        off = sorted(r["offset_mm"] for r in ends)
        lines.append(
            f"| {sub} | {len(ends)} | {statistics.median(off):.1f} / {off[int(0.9 * (len(off) - 1))]:.1f} | "
            f"{statistics.median(r['yaw_rad'] for r in ends):.2f} | {statistics.median(r['est_err_mm'] for r in every):.1f}, "
            f"{statistics.median(r['est_yaw_err_rad'] for r in every):.2f} |"
        )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    args.out.with_suffix(".json").write_text(json.dumps({"outcomes": outcomes, "rows": rows}, indent=1) + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
