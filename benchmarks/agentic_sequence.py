"""The scheduler as a sequence model over Ψ (``learner.model=gru``) against the MLP over Ψ's feature row.

    nice -n 19 .venv/bin/python benchmarks/agentic_sequence.py --out benchmarks/results/agentic_sequence.json

Per task, traced runs as in ``agentic_components.py`` (rule scheduler, expert actor, oracle verifier; clean, dropped
objects, corrupted chunks, and a random scheduler for blocked decisions, seeds < 100000; evaluation with dropped
objects, seeds 100000+). Per world, four schedulers, seed 0, trained unmasked: ``mlp`` and ``gru`` on all the
training traces, and ``weak`` versions of both on 2 clean episodes (300 steps). Reported per task: agreement with the
rule scheduler on the evaluation traces (unmasked, masked), the invalid (not admissible) rate of their unmasked
and masked proposals, and closed-loop success with the scheduler masked and unmasked (what the guards blocked).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from agentic_common import DROP_DMC, DROP_TOY, RESULTS, closed_loop, collect_task, task_overrides, write_json


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", nargs="+", default=["toy_pick", "toy_sort", "lift_brick"])
    ap.add_argument("--train", type=int, default=20, help="episodes per training run (clean, drop, nan); random gets a third")
    ap.add_argument("--eval", type=int, default=20)
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--data", default="/work/data/agentic/sequence")
    ap.add_argument("--out", default=str(RESULTS / "agentic_sequence.json"))
    a = ap.parse_args()
    import torch
    from omegaconf import OmegaConf

    from learning.agentic.deploy import LearnedScheduler
    from learning.agentic.samples import samples_from_runs
    from learning.agentic.train import decision_metrics, scheduler_arrays, train_scheduler

    root = Path(a.data)
    out_path = Path(a.out)
    base = OmegaConf.to_container(OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "learner" / "scheduler.yaml"))
    assert isinstance(base, dict)
    arms = {
        "mlp": {**base, "steps": a.steps},
        "gru": {**base, "steps": a.steps, "model": "gru", "hidden": 64, "batch_size": 128},
        "mlp weak": {**base, "steps": 300, "episodes": 2},
        "gru weak": {**base, "steps": 300, "episodes": 2, "model": "gru", "hidden": 64, "batch_size": 128},
    }
    result: dict[str, Any] = {
        "tasks": a.tasks,
        "train_episodes_per_run": a.train,
        "eval_episodes": a.eval,
        "arms": {k: {x: v[x] for x in ("model", "hidden", "layers", "steps", "batch_size", "episodes") if x in v} for k, v in arms.items()},
        "seeds": "train: clean 0-, drop 1000-, nan 2000-, random 3000-; eval 100000- (dropped objects)",
        "cells": {},
    }
    runs: dict[str, dict[str, Path]] = {}
    t0 = time.perf_counter()
    for task in a.tasks:
        runs[task] = collect_task(
            task, root, {"clean": a.train, "drop": a.train, "nan": a.train, "random": max(1, a.train // 3), "eval": a.eval}
        )
    result["collect_s"] = round(time.perf_counter() - t0, 1)
    worlds = {"toy": [t for t in a.tasks if t.startswith("toy")], "dm_control": [t for t in a.tasks if not t.startswith("toy")]}
    torch.set_num_threads(1)
    for world, tasks in worlds.items():
        if not tasks:
            continue
        dirs = [str(runs[t][k]) for t in tasks for k in ("clean", "drop", "nan", "random")]
        for arm, cfg in arms.items():
            out = root / "models" / world / arm.replace(" ", "_")
            data = dirs if "weak" not in arm else [str(runs[tasks[0]]["clean"])]
            m = train_scheduler(cfg, data, out, seed=0)
            result["cells"][f"{world}|{arm}|training"] = {
                k: m[k] for k in ("train_s", "train_decisions", "eval_decisions", "negatives", "parameters", "eval")
            }
            sched = None
            for task in tasks:
                ev = samples_from_runs([runs[task]["eval"]], ["scheduler"])["scheduler"]
                if sched is None:
                    from engine import compose, validate_config

                    sched = LearnedScheduler.load(out / "checkpoint", validate_config(compose(task_overrides(task))).compiled)
                keep = [s for s in ev if s.blocked is None and sched.encoder.label_index(s.label) >= 0]
                x, msk, y = scheduler_arrays(keep, sched.encoder)
                offline = decision_metrics(sched.net, x, msk, y)
                drop = DROP_TOY if task.startswith("toy") else DROP_DMC
                closed = {}
                for masked in (True, False):
                    overrides = [
                        *task_overrides(task),
                        drop,
                        "scheduler=learned",
                        f"scheduler.checkpoint={out / 'checkpoint'}",
                        f"scheduler.mask={str(masked).lower()}",
                    ]
                    if "weak" in arm:
                        overrides.append("loop.budgets.steps=200")  # a stuck weak scheduler ends by the step budget
                    closed["masked" if masked else "unmasked"] = closed_loop(overrides, [100000 + i for i in range(a.eval)])
                result["cells"][f"{task}|{arm}"] = {"offline": offline, "decisions": len(keep), **closed}
                print(
                    f"{task}|{arm}: offline {offline}, closed masked {closed['masked']['success']:.2f} unmasked {closed['unmasked']['success']:.2f} (blocked {closed['unmasked']['blocked_codes']})",
                    flush=True,
                )
                write_json(out_path, result)
    result["wall_s"] = round(time.perf_counter() - t0, 1)
    write_json(out_path, result)


if __name__ == "__main__":
    main()
