"""Planner-set chunk budgets and the learned planner: what per-subgoal budgets do to success and episode length.

    nice -n 19 .venv/bin/python benchmarks/agentic_budgets.py --tasks toy_pick toy_sort lift_brick place_brick \
        --out benchmarks/results/agentic_budgets.json

Per world (toy; dm_control): clean expert demonstrations (rule scheduler, oracle verifier, template planner; seeds
0…N-1) → ``esk train learner=planner``'s code, which writes ``budgets.json`` (chunks per subgoal verb: the 95th
percentile of the chunks the demonstrations spent, + 1) and trains the learned planner. Then, per task, on evaluation
seeds 100000+ (never used to tune anything), with dropped objects (p = 0.5), without faults, and with an actor
slower than the demonstrations' (``slow``: chunks of half the length, so every subgoal needs about twice the chunks
the budgets were estimated from):

- ``static``: the template planner, every subgoal gets the loop's ``chunks_per_subgoal`` (6);
- ``demo budgets``: the template planner with ``planner.budgets=budgets.json``;
- ``learned planner``: ``planner=learned`` (the plan and its budgets predicted from instruction + first observation).

Reported: success, mean env steps, mean chunks, recoveries and ``budget_exhausted`` failures per episode, and the
learned planner's plan exact-match (subgoals; subgoals and budgets) on the planner calls of the evaluation traces.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

from agentic_common import DROP_DMC, DROP_TOY, RESULTS, run_into, task_overrides, write_json


def learner_cfg(steps: int) -> dict[str, Any]:
    """The shipped planner learner config with ``steps``."""
    from omegaconf import OmegaConf

    cfg = OmegaConf.to_container(OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "learner" / "planner.yaml"))
    assert isinstance(cfg, dict)
    return {**cfg, "steps": steps}


def cell(summary: dict[str, Any]) -> dict[str, Any]:
    """Success and per-episode means of a run's summary."""
    eps = summary["episodes"]
    n = max(len(eps), 1)
    return {
        "episodes": len(eps),
        "success": sum(bool(e["success"]) for e in eps) / n,
        "mean_env_steps": sum(e["env_steps"] for e in eps) / n,
        "mean_chunks": sum(e["chunks"] for e in eps) / n,
        "recoveries": sum(e["recoveries"] for e in eps) / n,
        "budget_exhausted": sum((e.get("failures_by_code") or {}).get("budget_exhausted", 0) for e in eps) / n,
        "reasons": dict(sorted({r: sum(e["reason"] == r for e in eps) for r in {e["reason"] for e in eps}}.items())),
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", nargs="+", default=["toy_pick", "toy_sort", "lift_brick", "place_brick"])
    ap.add_argument("--demos", type=int, default=30, help="clean demonstrations per task (seeds 0…)")
    ap.add_argument("--eval", type=int, default=20, help="evaluation episodes per cell (seeds 100000…)")
    ap.add_argument("--steps", type=int, default=600, help="planner training steps")
    ap.add_argument("--data", default="/work/data/agentic/budgets")
    ap.add_argument("--out", default=str(RESULTS / "agentic_budgets.json"))
    a = ap.parse_args()
    from learning.agentic.planner import LearnedPlanner, decode, known_budgets, plan_match, planner_data, train_planner

    root = Path(a.data)
    out_path = Path(a.out)
    result: dict[str, Any] = json.loads(out_path.read_text()) if out_path.is_file() else {}
    result.update({"tasks": a.tasks, "demos_per_task": a.demos, "eval_episodes": a.eval, "planner_steps": a.steps})
    result.setdefault("worlds", {})
    result.setdefault("cells", {})
    worlds = {"toy": [t for t in a.tasks if t.startswith("toy")], "dm_control": [t for t in a.tasks if not t.startswith("toy")]}
    for world, tasks in worlds.items():
        if not tasks:
            continue
        demo_dirs = []
        t0 = time.perf_counter()
        for task in tasks:
            d = root / task / "demos"
            s = run_into(d, [*task_overrides(task), "seed=0", f"run.episodes={a.demos}"])
            print(f"  {task}/demos: {len(s['episodes'])} episodes, success {s['success_rate']:.2f}", flush=True)
            demo_dirs.append(str(d))
        collect_s = time.perf_counter() - t0
        model = root / "models" / world
        m = train_planner(learner_cfg(a.steps), demo_dirs, model, seed=0)
        result["worlds"][world] = {"tasks": tasks, "collect_s": round(collect_s, 1), "training": m}
        write_json(out_path, result)
        budgets, ckpt = model / "budgets.json", model / "checkpoint"
        planner = LearnedPlanner.load(ckpt)
        for task in tasks:
            drop = DROP_TOY if task.startswith("toy") else DROP_DMC
            base = [*task_overrides(task), "seed=100000", f"run.episodes={a.eval}"]
            arms = {
                "static": [],
                "demo budgets": [f"planner.budgets={budgets}"],
                "learned planner": ["planner=learned", f"planner.checkpoint={ckpt}"],
            }
            slow = ["actor.horizon=4"] if task.startswith("toy") else ["actor.horizon=8"]  # half the demonstrations' chunk
            for fault_name, fault in (("drop", [drop]), ("clean", []), ("slow", slow)):
                for arm, extra in arms.items():
                    key = f"{task}|{fault_name}|{arm}"
                    t1 = time.perf_counter()
                    d = root / task / f"eval_{fault_name}_{arm.replace(' ', '_')}"
                    s = run_into(d, [*base, *fault, *extra])
                    result["cells"][key] = {**cell(s), "wall_s": round(time.perf_counter() - t1, 1)}
                    print(f"  {key}: {result['cells'][key]}", flush=True)
                    write_json(out_path, result)
            # plan exact-match of the learned planner on the evaluation traces' planner calls (inputs as deployed)
            samples = planner_data(
                [str(root / task / "eval_clean_static"), str(root / task / "eval_drop_static")], planner.config["budgets"]
            )
            pred = []
            for s in samples:
                ids, x = planner.inputs(s.instruction, s.observation)
                pred.append(known_budgets(decode(planner.net, planner.coder, ids, x, planner.max_len), planner.config["budgets"])[0])
            result["cells"][f"{task}|plan_match"] = {**plan_match(pred, samples), "calls": len(samples)}
            print(f"  {task} plan match: {result['cells'][f'{task}|plan_match']}", flush=True)
            write_json(out_path, result)
    result["mean_wall_note"] = "2 shared cores; wall times are upper bounds"
    write_json(out_path, result)
    print(json.dumps({k: v for k, v in result["cells"].items()}, indent=1, default=float)[:4000])


if __name__ == "__main__":
    main()
