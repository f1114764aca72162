"""Benchmark the manipulation world: scripted expert + oracle verifier under a simple driver loop.

    python benchmarks/world_expert.py --tasks lift_brick put_box_in_zone --seeds 50 --horizon 16 [--vision]

Prints success per task, median control steps, median chunks per subgoal verb, the expert's planning
time per chunk and episodes/s. The driver below is a development stand-in for the real agent loop.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from engine.components import ActRequest, Subgoal, VerifyRequest  # noqa: E402
from envs import make_env  # noqa: E402
from envs.tasks import task_names  # noqa: E402
from policies.expert import ScriptedExpert  # noqa: E402
from policies.oracle import OracleVerifier  # noqa: E402


def run_episode(env, expert, oracle, seed: int, horizon: int = 16, max_recoveries: int = 3) -> dict:
    """Drive one episode subgoal by subgoal; on ``recover`` restart from the object's last approach.

    Observes after every chunk, as the agent loop does (that is where vision pays for rendering).
    """
    env.reset(seed)
    plan = tuple(Subgoal.parse(t) for t in env.plan_template)
    index, on_subgoal, recoveries, verdict = 0, 0, 0, None
    chunks, act_s = defaultdict(list), []
    while env.steps < env.max_steps:
        request = ActRequest(env.instruction, plan[index], env.observe(), min(horizon, env.max_steps - env.steps),
                             world=env.world(), plan=plan)
        t0 = time.perf_counter()
        chunk = expert.act(request)
        act_s.append(time.perf_counter() - t0)
        for action in chunk:
            env.step(action)
        on_subgoal += 1
        verdict = oracle.verify(VerifyRequest(env.instruction, plan[index], {}, on_subgoal, plan, index, env.world()))
        if verdict.route in ("advance", "finish"):
            chunks[plan[index].verb].append(on_subgoal)
            if verdict.route == "finish":
                break
            index, on_subgoal = index + 1, 0
        elif verdict.route == "recover":
            recoveries += 1
            if recoveries > max_recoveries:
                break
            index, on_subgoal = _restart(plan, index), 0
    return {"seed": seed, "success": env.evaluate(), "steps": env.steps, "chunks": dict(chunks),
            "recoveries": recoveries, "act_ms": 1000 * statistics.mean(act_s) if act_s else 0.0,
            "failure": verdict.failure if verdict else None, "subgoal": plan[index].text}


def _restart(plan, index: int) -> int:
    obj = plan[index].object
    for i in range(index, -1, -1):
        if plan[i].object == obj and plan[i].verb == "approach":
            return i
    return index


def raw_steps_per_s(env, steps: int = 300) -> float:
    """Bare stepping speed of the same env with random actions (the reference for episode speed)."""
    rng = np.random.default_rng(0)
    env.reset(0)
    actions = rng.uniform(env.action_spec.minimum, env.action_spec.maximum, size=(steps, 9))
    t0 = time.perf_counter()
    for action in actions:
        env.step(action)
    return steps / (time.perf_counter() - t0)


def bench_task(name: str, seeds: int, horizon: int, vision: bool) -> dict:
    """Run ``seeds`` episodes of task ``name`` and summarise them."""
    env = make_env(name, vision=vision)
    expert, oracle = ScriptedExpert(env), OracleVerifier(env)
    raw = raw_steps_per_s(env)
    t0 = time.perf_counter()
    results = []
    for seed in range(seeds):
        results.append(run_episode(env, expert, oracle, seed, horizon))
    wall = time.perf_counter() - t0
    env.close()
    per_verb = defaultdict(list)
    for r in results:
        for verb, counts in r["chunks"].items():
            per_verb[verb].extend(counts)
    return {"task": name, "success": sum(r["success"] for r in results) / len(results),
            "median_steps": statistics.median(r["steps"] for r in results),
            "chunks": {v: statistics.median(c) for v, c in sorted(per_verb.items())},
            "act_ms": statistics.mean(r["act_ms"] for r in results), "eps_per_s": len(results) / wall,
            "steps_per_s": sum(r["steps"] for r in results) / wall, "raw_steps_per_s": raw,
            "failed": [(r["seed"], r["subgoal"], r["failure"]) for r in results if not r["success"]][:8]}


def main(argv: list[str] | None = None) -> int:
    """Parse flags, run the benchmark, print one line per task."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="*", default=None, help="task names (default: all in conf/task)")
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--horizon", type=int, default=16)
    parser.add_argument("--vision", action="store_true", help="observations include front_close images (rendered per chunk)")
    args = parser.parse_args(argv)
    for name in args.tasks or task_names():
        row = bench_task(name, args.seeds, args.horizon, args.vision)
        print(f"{row['task']:18s} success {row['success']:.2f}  median steps {row['median_steps']:.0f}  "
              f"act {row['act_ms']:.2f} ms/chunk  {row['eps_per_s']:.2f} episodes/s  "
              f"{row['steps_per_s']:.0f} steps/s (bare {row['raw_steps_per_s']:.0f})  chunks {row['chunks']}"
              + (f"  failed {row['failed']}" if row["failed"] else ""), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
