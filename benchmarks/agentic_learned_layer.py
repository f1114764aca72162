"""The whole agentic layer learned — planner, verifier and scheduler — with the expert actor, per task.

    nice -n 19 .venv/bin/python benchmarks/agentic_learned_layer.py --out benchmarks/results/agentic_learned_layer.json

Models: the learned planners of ``agentic_budgets.py`` (``--planners``), the schedulers of ``agentic_sequence.py``
(``--schedulers``; MLP and GRU), and features verifiers trained here (seed 0, the shipped config) on the sequence
benchmark's clean / dropped / corrupted-chunk training traces (seeds < 100000) of each world. Evaluation: seeds
100000+ with dropped objects; rows: oracle + rule + template (reference), then everything learned (MLP scheduler), then
with the GRU scheduler. The actor is the scripted expert: a learned actor was not retrained here (see agentic.md).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from agentic_common import DROP_DMC, DROP_TOY, RESULTS, closed_loop, task_overrides, write_json


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", nargs="+", default=["toy_pick", "toy_sort", "lift_brick"])
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--planners", default="/work/data/agentic/budgets/models")
    ap.add_argument("--schedulers", default="/work/data/agentic/sequence/models")
    ap.add_argument("--traces", default="/work/data/agentic/sequence")
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--out", default=str(RESULTS / "agentic_learned_layer.json"))
    a = ap.parse_args()
    from omegaconf import OmegaConf

    from learning.agentic.train import train_verifier

    base = OmegaConf.to_container(OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "learner" / "verifier.yaml"))
    assert isinstance(base, dict)
    seeds = list(range(100000, 100000 + a.episodes))
    out: dict[str, Any] = {
        "tasks": a.tasks,
        "seeds": [seeds[0], seeds[-1]],
        "faults": "dropped objects (p = 0.5)",
        "rows": {},
        "verifiers": {},
    }
    t0 = time.perf_counter()
    verifiers: dict[str, Path] = {}
    for task in a.tasks:
        world = "toy" if task.startswith("toy") else "dm_control"
        if world not in verifiers:
            tasks = [t for t in a.tasks if t.startswith("toy") == (world == "toy")]
            dirs = [str(Path(a.traces) / t / k) for t in tasks for k in ("clean", "drop", "nan")]
            vdir = Path(a.traces) / "models" / world / "verifier"
            m = train_verifier({**base, "steps": a.steps}, dirs, vdir, seed=0)
            out["verifiers"][world] = {k: m[k] for k in ("train_samples", "eval_samples", "eval_accuracy", "train_s", "parameters")}
            verifiers[world] = vdir / "checkpoint"
        plan = ["planner=learned", f"planner.checkpoint={Path(a.planners) / world / 'checkpoint'}"]
        ver = ["verifier=learned", f"verifier.checkpoint={verifiers[world]}"]
        sched = {m: ["scheduler=learned", f"scheduler.checkpoint={Path(a.schedulers) / world / m / 'checkpoint'}"] for m in ("mlp", "gru")}
        drop = DROP_TOY if task.startswith("toy") else DROP_DMC
        rows = {
            "oracle verifier, rule scheduler, template planner (expert actor)": [],
            "learned planner + learned verifier + learned scheduler (MLP, masked)": [*plan, *ver, *sched["mlp"]],
            "learned planner + learned verifier + learned scheduler (GRU, masked)": [*plan, *ver, *sched["gru"]],
        }
        for name, extra in rows.items():
            model = "gru" if "GRU" in name else "mlp"
            if extra and not (Path(a.schedulers) / world / model / "metrics.json").is_file():  # written when training ends
                print(f"{task} | {name}: skipped, no trained {model} scheduler yet", flush=True)
                continue
            r = closed_loop([*task_overrides(task), drop, *extra], seeds)
            out["rows"][f"{task}|{name}"] = r
            print(f"{task} | {name}: {r}", flush=True)
            write_json(Path(a.out), out)
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    write_json(Path(a.out), out)


if __name__ == "__main__":
    main()
