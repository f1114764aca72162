"""Learned verifier and learned scheduler: offline agreement on held-out traces and closed-loop success.

    nice -n 10 .venv/bin/python benchmarks/agentic_components.py --tasks toy_pick lift_brick place_brick \
        --out benchmarks/results/agentic_components.json

Per task: collect traced runs with the rule scheduler, the expert actor and the oracle verifier (seeds < 100000:
clean, with dropped objects, with corrupted chunks, and a random scheduler for blocked decisions), plus an
evaluation run (seeds 100000+, with dropped objects). Train one verifier and one scheduler per world (toy; the
dm_control tasks together) with ``esk train``'s code, then report

- verifier: accuracy against the oracle's verdicts on the evaluation traces, per task, and the confusion;
  closed-loop success with ``verifier=learned`` replacing the oracle (expert actor, rule scheduler);
- scheduler: decision agreement with the rule scheduler on the evaluation traces (masked and unmasked), the
  invalid-decision rate (unmasked, masked); closed-loop success with ``scheduler=learned`` masked and unmasked,
  and what the guards blocked, by code (masked must show no ``not_admissible``).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np
from agentic_common import DATA, DROP_DMC, DROP_TOY, RESULTS, closed_loop, collect_task, task_overrides, write_json


def learner_cfg(name: str, steps: int) -> dict[str, Any]:
    """The shipped learner config with ``steps``."""
    from omegaconf import OmegaConf

    cfg = OmegaConf.to_container(OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "learner" / f"{name}.yaml"))
    assert isinstance(cfg, dict)
    return {**cfg, "steps": steps}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", nargs="+", default=["toy_pick", "lift_brick", "place_brick"])
    ap.add_argument("--train", type=int, default=30, help="episodes per training run (clean, drop, nan); random gets a third")
    ap.add_argument("--eval", type=int, default=20, help="evaluation episodes (seeds 100000+)")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--out", default=str(RESULTS / "agentic_components.json"))
    a = ap.parse_args()
    from learning.agentic.deploy import LearnedScheduler, LearnedVerifier
    from learning.agentic.encode import PsiEncoder
    from learning.agentic.samples import run_config, samples_from_runs
    from learning.agentic.train import confusion, decision_metrics, scheduler_arrays, train_scheduler, train_verifier, verifier_arrays

    result: dict[str, Any] = {
        "tasks": a.tasks,
        "train_episodes_per_run": a.train,
        "eval_episodes": a.eval,
        "steps": a.steps,
        "seeds": "train < 100000, eval 100000+",
    }
    runs: dict[str, dict[str, Path]] = {}
    for task in a.tasks:
        sizes = {"clean": a.train, "drop": a.train, "nan": a.train, "random": max(1, a.train // 3), "eval": a.eval}
        runs[task] = collect_task(task, DATA, sizes)
    worlds = {"toy": [t for t in a.tasks if t.startswith("toy")], "dm_control": [t for t in a.tasks if not t.startswith("toy")]}
    for world, tasks in worlds.items():
        if not tasks:
            continue
        train_dirs = [str(runs[t][k]) for t in tasks for k in ("clean", "drop", "nan", "random")]
        out = DATA / "models" / world
        t0 = time.perf_counter()
        vm = train_verifier(learner_cfg("verifier", a.steps), [d for d in train_dirs if not d.endswith("random")], out / "verifier", seed=0)
        sm = train_scheduler(learner_cfg("scheduler", a.steps), train_dirs, out / "scheduler", seed=0)
        result[f"{world}_training"] = {"verifier": vm, "scheduler": sm, "wall_s": round(time.perf_counter() - t0, 1)}
        ver = LearnedVerifier.load(out / "verifier" / "checkpoint")
        for task in tasks:
            ev = samples_from_runs([runs[task]["eval"]], ["verifier", "scheduler"])
            x, ids = verifier_arrays(ev["verifier"], ver.encoder, ver.vocab)
            import torch

            with torch.no_grad():
                pred = (
                    ver.net(torch.from_numpy((x - ver.norm["f_mean"]) / ver.norm["f_std"]).float(), torch.from_numpy(ids)).argmax(1).numpy()
                )
            y = np.array([ver.classes.index(s.label) if s.label in ver.classes else -1 for s in ev["verifier"]])
            compiled = __import__("engine").validate_config(run_config(runs[task]["eval"])).compiled
            sched = LearnedScheduler.load(out / "scheduler" / "checkpoint", compiled)
            enc: PsiEncoder = sched.encoder
            sx, sm_, sy = scheduler_arrays(ev["scheduler"], enc)
            drop = DROP_TOY if task.startswith("toy") else DROP_DMC
            base = [*task_overrides(task), drop]
            seeds = list(range(100000, 100000 + a.eval))
            row: dict[str, Any] = {
                "verifier_eval_calls": len(y),
                "verifier_accuracy": float((pred == y).mean()) if len(y) else None,
                "verifier_confusion": confusion(y[y >= 0], pred[y >= 0], ver.classes),
                "scheduler_eval_decisions": len(sy),
                "scheduler_offline": decision_metrics(sched.net, sx, sm_, sy),
            }
            ckv = out / "verifier" / "checkpoint"
            cks = out / "scheduler" / "checkpoint"
            row["closed_loop"] = {
                "oracle_rule": closed_loop(base, seeds),
                "learned_verifier": closed_loop([*base, "verifier=learned", f"verifier.checkpoint={ckv}"], seeds),
                "learned_scheduler_masked": closed_loop([*base, "scheduler=learned", f"scheduler.checkpoint={cks}"], seeds),
                "learned_scheduler_unmasked": closed_loop(
                    [*base, "scheduler=learned", f"scheduler.checkpoint={cks}", "scheduler.mask=false"], seeds
                ),
                "learned_verifier_and_scheduler": closed_loop(
                    [*base, "verifier=learned", f"verifier.checkpoint={ckv}", "scheduler=learned", f"scheduler.checkpoint={cks}"], seeds
                ),
            }
            result[task] = row
            print(task, {k: v for k, v in row.items() if k != "verifier_confusion"}, flush=True)
            write_json(Path(a.out), result)
    write_json(Path(a.out), result)


if __name__ == "__main__":
    main()
