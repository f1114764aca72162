"""GRPO for the scheduler from a deliberately weak SFT model, against the same budget of extra SFT.

    nice -n 10 .venv/bin/python benchmarks/agentic_grpo.py --iterations 20 --out benchmarks/results/agentic_grpo.json
    nice -n 19 .venv/bin/python benchmarks/agentic_grpo.py --task lift_brick --iterations 12 --eval-every 2 \
        --out benchmarks/results/agentic_grpo_lift.json          # dm_control, expert actor, oracle verifier
    .venv/bin/python benchmarks/agentic_grpo.py --time-workers 2 --workers 2 --iterations 3   # wall time, 1 vs 2 workers

``--task``: ``toy_pick`` (default; the toy world, ``drop_held`` at the 3rd chunk) or a dm_control task (the
expert actor and the oracle verifier of the task's config, ``drop_held`` on the first ``lift`` chunk), both with
p = 0.5 and ``loop.budgets.steps=--loop-steps``, so that the recovery decisions after a dropped object matter.

1. Weak SFT: ``esk train learner=scheduler`` on ``--weak-episodes`` clean rule-scheduler traces (no faults), few steps.
2. GRPO (``esk train learner=scheduler algo=grpo init=WEAK``'s code): rollouts with dropped objects, unmasked (the
   guards block what is not admissible), training seeds 0..``--train-seeds``-1, evaluated greedily every
   ``--eval-every`` iterations on seeds 100000+ (masked and unmasked).
3. Extra SFT with the same budget: at each evaluation point, an SFT model trained from scratch on the weak
   model's traces plus as many *new* rule-scheduler episodes (same rollout config, seeds 0..) as GRPO had rolled
   out by then, for as many optimizer updates as the weak model plus GRPO's updates, evaluated the same way.

Evaluation: greedy unmasked, greedy masked, and sampled unmasked (the policy GRPO optimizes, temperature 1, the
same sampler seeds for every model).

Prints and writes the two curves (success, invalid-decision rate) with episode counts and wall times.

``--workers N``: GRPO's rollouts on N loky worker processes (``learner.grpo.workers``). ``--time-workers R``: instead
of the curves, R interleaved rounds of the same GRPO run (``--iterations``, evaluations included) with 1 and with
``--workers`` processes, each into a fresh dir: wall times, the load average around each run, and whether the
rollout histories, curves and weights are equal (``agentic_grpo_workers[_TASK].json``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from agentic_common import DATA, DROP_DMC, DROP_TOY, RESULTS, closed_loop, run_into, task_overrides, write_json


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--iterations", type=int, default=20)
    ap.add_argument("--eval-every", type=int, default=5)
    ap.add_argument("--groups", type=int, default=4)
    ap.add_argument("--group-size", type=int, default=8)
    ap.add_argument("--weak-episodes", type=int, default=2)
    ap.add_argument("--weak-steps", type=int, default=60)
    ap.add_argument("--eval", type=int, default=16)
    ap.add_argument("--blocked-advantage", type=float, default=1.0, help="per-decision advantage penalty of a blocked decision")
    ap.add_argument("--task", default="toy_pick", help="toy_pick (toy world) or a dm_control task (expert actor)")
    ap.add_argument("--train-seeds", type=int, default=8, help="rollout task conditions: training seeds 0..N-1")
    ap.add_argument("--loop-steps", type=int, default=200, help="loop.budgets.steps of every rollout (a stuck episode ends)")
    ap.add_argument("--root", default=None, help="data and run dirs (default outputs/agentic/grpo[_TASK])")
    ap.add_argument("--out", default=None, help="result JSON (default benchmarks/results/agentic_grpo[_TASK].json)")
    ap.add_argument("--workers", type=int, default=1, help="learner.grpo.workers: rollout processes (1: this one)")
    ap.add_argument("--time-workers", type=int, default=0, help="R > 0: time R interleaved rounds of 1 vs --workers")
    a = ap.parse_args()
    suffix = "" if a.task == "toy_pick" else f"_{a.task}"
    a.out = a.out or str(RESULTS / f"agentic_grpo{'_workers' if a.time_workers else ''}{suffix}.json")
    from learning.agentic.deploy import LearnedScheduler
    from learning.agentic.grpo import Rollouts, evaluate, train_grpo
    from learning.agentic.train import train_scheduler

    root = Path(a.root) if a.root else DATA / f"grpo{suffix}"
    toy = a.task.startswith("toy")
    base_overrides = task_overrides(a.task)
    rollout = [*base_overrides, f"loop.budgets.steps={a.loop_steps}", DROP_TOY if toy else DROP_DMC]
    seeds = list(range(100000, 100000 + a.eval))
    t0 = time.perf_counter()
    weak_runs = run_into(root / "weak_data", [*base_overrides, "seed=0", f"run.episodes={a.weak_episodes}"])
    del weak_runs
    base = {
        "name": "scheduler",
        "steps": a.weak_steps,
        "batch_size": 256,
        "lr": 2e-3,
        "weight_decay": 1e-4,
        "hidden": 128,
        "layers": 2,
        "eval_fraction": 0.0,
        "eval_every": 1000,
        "checkpoint_every": 1000,
        "threads": 1,
        "resume": False,
        "teachers": ["rule"],
        "negative_weight": 0.5,
        "episodes": None,
    }
    weak = train_scheduler(dict(base), [str(root / "weak_data")], root / "weak", seed=0, log=lambda m: None)
    print(f"weak SFT: {a.weak_episodes} episodes, {a.weak_steps} steps, {weak['train_s']}s", flush=True)
    g = {
        "overrides": rollout,
        "seeds": list(range(a.train_seeds)),
        "groups": a.groups,
        "group_size": a.group_size,
        "iterations": a.iterations,
        "epochs": 4,
        "lr": 3e-3,
        "clip": 0.2,
        "kl": 0.02,
        "mask": False,
        "temperature": 1.0,
        "blocked_penalty": 0.5,
        "blocked_advantage": a.blocked_advantage,
        "step_penalty": 0.0,
        "eval_seeds": seeds,
        "eval_every": a.eval_every,
        "workers": a.workers,
    }
    if a.time_workers:
        _time_workers(a, {**base, "grpo": g}, root, rollout)
        return
    t_grpo = time.perf_counter()
    gm = train_grpo({**base, "grpo": g}, str(root / "weak" / "checkpoint"), root / "grpo_run", seed=0, log=lambda m: print(m, flush=True))
    grpo_s = time.perf_counter() - t_grpo
    import json

    curve = json.loads((root / "grpo_run" / "curve.json").read_text())
    # extra SFT with the same budget (episodes, optimizer updates)
    sft_curve: list[dict[str, Any]] = []
    rollouts = Rollouts(rollout)
    t_sft = time.perf_counter()
    for point in curve:
        n_eps, updates = int(point["episodes"]), int(point["iteration"]) * g["epochs"]
        dirs = [str(root / "weak_data")]
        t_data = time.perf_counter()
        if n_eps:
            run_into(root / "sft_data", [*rollout, "seed=0", f"run.episodes={n_eps}"])
            dirs.append(str(root / "sft_data"))
        data_s, t1 = time.perf_counter() - t_data, time.perf_counter()
        out = root / f"sft_{n_eps}"
        if n_eps:
            train_scheduler({**base, "steps": a.weak_steps + updates}, dirs, out, seed=0, log=lambda m: None)
        ck = (out if n_eps else root / "weak") / "checkpoint"
        from engine import compose, validate_config

        compiled = validate_config(compose(rollout)).compiled
        row: dict[str, Any] = {
            "iteration": point["iteration"],
            "episodes": n_eps,
            "updates": a.weak_steps + updates,
            "data_s": round(data_s, 1),
            "train_s": round(time.perf_counter() - t1, 1),
        }
        t_eval = time.perf_counter()
        for key, mask, sample in (("unmasked", False, False), ("masked", True, False), ("sampled", False, True)):
            e = evaluate(rollouts, LearnedScheduler.load(ck, compiled, mask=mask), seeds, sample=sample)
            row[f"success_{key}"], row[f"invalid_{key}"] = e["success"], e["invalid_rate"]
        row["eval_s"] = round(time.perf_counter() - t_eval, 1)
        sft_curve.append(row)
        print("extra SFT", row, flush=True)
    rollouts.close()
    sft_s = time.perf_counter() - t_sft
    rule = closed_loop(rollout, seeds)
    result = {
        "world": (
            f"toy ({a.task}, drop_held at the 3rd chunk with p=0.5, loop.budgets.steps={a.loop_steps})"
            if toy
            else f"dm_control ({a.task}, expert actor, oracle verifier, drop_held on the first lift chunk with p=0.5, "
            f"loop.budgets.steps={a.loop_steps})"
        ),
        "task": a.task,
        "rollout_overrides": rollout,
        "weak_sft": {"episodes": a.weak_episodes, "steps": a.weak_steps, "train_s": weak["train_s"]},
        "grpo": {
            **{k: v for k, v in g.items() if k != "overrides"},
            "rollout_overrides": rollout,
            "wall_s": round(grpo_s, 1),
            "rollout_episodes": gm["rollout_episodes"],
        },
        "grpo_curve": curve,
        "extra_sft_curve": sft_curve,
        "extra_sft_wall_s": round(sft_s, 1),
        "rule_scheduler": rule,
        "eval_seeds": [seeds[0], seeds[-1]],
        "wall_s": round(time.perf_counter() - t0, 1),
    }
    write_json(Path(a.out), result)
    _plot(curve, sft_curve, Path(a.out).with_suffix(".png"))
    print(f"wrote {a.out}", flush=True)


def _time_workers(a: Any, learner: dict[str, Any], root: Path, rollout: list[str]) -> None:
    """R interleaved rounds of the same GRPO run with 1 and with ``--workers`` processes; wall times and equality."""
    import itertools
    import json
    import os
    import shutil
    import statistics

    import torch

    from learning.agentic.grpo import train_grpo
    from learning.checkpoint import load

    counts = (1, a.workers if a.workers > 1 else 2)
    runs: list[dict[str, Any]] = []
    for r in range(a.time_workers):
        for w in counts:
            out = root / f"workers_{w}"
            shutil.rmtree(out, ignore_errors=True)
            load_before, t = os.getloadavg()[0], time.perf_counter()
            said: list[tuple[float, str]] = []
            m = train_grpo(
                {**learner, "grpo": {**learner["grpo"], "workers": w}},
                str(root / "weak" / "checkpoint"),
                out,
                log=lambda s, t=t, said=said: said.append((time.perf_counter() - t, s)),
            )
            row = {"round": r, "workers": w, "wall_s": round(time.perf_counter() - t, 2), "load1_before": load_before}
            # the first evaluation (the pool's start-up included), then each iteration's rollouts + update
            ends = [x for x, s in said if " rollouts " in s]
            row["first_eval_s"] = round(next(x for x, s in said if s.startswith("iteration 0:")), 2)
            steps = [b - a for a, b in itertools.pairwise(ends)]
            row["per_iteration_s"] = round(statistics.median(steps), 3) if steps else None
            row |= {"load1_after": os.getloadavg()[0], "rollout_episodes": m["rollout_episodes"]}
            runs.append(row)
            print(row, flush=True)
        strip = lambda d: [{k: v for k, v in x.items() if k != "wall_s"} for x in json.loads((root / d / "curve.json").read_text())]
        same_rollouts = all(
            (root / f"workers_{w}" / "rollouts.json").read_text() == (root / "workers_1" / "rollouts.json").read_text() for w in counts
        )
        wa, wb = (load(root / f"workers_{w}" / "checkpoint")[0] for w in counts)
        same = same_rollouts and strip("workers_1") == strip(f"workers_{counts[1]}") and all(torch.equal(wa[k], wb[k]) for k in wa)
        runs[-1]["equal_to_serial"] = same
    walls = {w: [x["wall_s"] for x in runs if x["workers"] == w] for w in counts}
    result = {
        "rollout_overrides": rollout,
        "grpo": {k: v for k, v in learner["grpo"].items() if k not in ("overrides", "workers")},
        "workers": list(counts),
        "cpus": os.cpu_count(),
        "runs": runs,
        "median_wall_s": {str(w): statistics.median(v) for w, v in walls.items()},
        "equal_to_serial": all(x.get("equal_to_serial", True) for x in runs),
    }
    write_json(Path(a.out), result)
    print(f"wrote {a.out}: {result['median_wall_s']}, equal {result['equal_to_serial']}", flush=True)


def _plot(curve: list[dict[str, Any]], sft: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(9, 3.5))
    for rows, name in ((curve, "GRPO"), (sft, "extra SFT")):
        x = [r["episodes"] for r in rows]
        ax[0].plot(x, [r["success_unmasked"] for r in rows], "o-", label=f"{name} unmasked")
        ax[0].plot(x, [r["success_masked"] for r in rows], "s--", label=f"{name} masked")
        ax[0].plot(x, [r["success_sampled"] for r in rows], "^:", label=f"{name} sampled")
        ax[1].plot(x, [r["invalid_unmasked"] or 0 for r in rows], "o-", label=f"{name} unmasked")
        ax[1].plot(x, [r["invalid_sampled"] or 0 for r in rows], "^:", label=f"{name} sampled")
    ax[0].set_xlabel("rollout / demonstration episodes")
    ax[0].set_ylabel("closed-loop success (eval seeds)")
    ax[1].set_xlabel("rollout / demonstration episodes")
    ax[1].set_ylabel("invalid-decision rate")
    ax[0].legend(fontsize=7)
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    main()
