"""Engine overhead: compile time, decisions per second with no-op skills, per-decision cost by part.

    .venv/bin/python benchmarks/engine_overhead.py [--episodes 200]

Every figure is measured in this one run, side by side, on the toy world (no simulator): the skills are
the library's ``noop``/``scripted`` doubles, so what is timed is the runtime itself — guards, admissible
sets, invalidation, the context builder, the trace writer and the ``transitions`` machine.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from engine.app.config import compose, validate_config, validate_model
from engine.compile.compiler import compile_loop
from engine.plugins import load_all
from engine.record.trace import TraceWriter
from engine.runtime.loop import AgentLoop
from engine.spec.loop import LoopSpec
from engine.testing.doubles import ToyEnv
from policies.schedulers import RuleScheduler

TOY = ["task=toy_pick", "env=toy", "actor.horizon=8"]




def noop_loop(cfg: dict[str, Any]) -> dict[str, Any]:
    """The default loop with every skill replaced by a no-op; verify advances, recover retries."""
    loop = cfg["loop"]
    for art in loop["artifacts"].values():
        art["type"] = "any"  # no-op skills write placeholders
    for name, skill in loop["skills"].items():
        skill["fn"] = "noop"
        skill["params"] = {"horizon": 1} if skill.get("chunk") else {}
    loop["skills"]["verify_progress"].update(fn="scripted", params={"script": ["route:advance"]})
    loop["skills"]["recover"].update(fn="scripted", params={"script": ["route:retry"]})
    for skill in loop["skills"].values():
        skill["requires"] = []  # placeholders carry no readiness verdict
    loop["phases"]["preflight"]["exit"] = ["readiness"]
    return cfg


def median_time(fn: Any, n: int) -> float:
    samples = []
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return statistics.median(samples)



def run(episodes: int, trace_dir: Path | None, cfg: dict[str, Any]) -> tuple[int, float]:
    from policies.planners import TemplatePlanner

    v = validate_config(cfg)
    env = ToyEnv(v.task)
    loop = AgentLoop(v.compiled, env, RuleScheduler(v.compiled), planner=TemplatePlanner())
    decisions = 0
    t0 = time.perf_counter()
    for i in range(episodes):
        observers = []
        writer = None
        if trace_dir is not None:
            writer = TraceWriter(trace_dir / f"e{i}.jsonl")
            observers.append(writer)
        r = loop.run_episode(i, observers=observers)
        if writer:
            writer.close()
        decisions += r.stats["decisions"]
    return decisions, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=200)
    args = parser.parse_args()
    load_all()

    default = compose([])
    spec = validate_model(LoopSpec, default["loop"], "loop")
    compile_s = median_time(lambda: compile_loop(spec), 20)
    validate_s = median_time(lambda: validate_config(default), 20)

    # no-op skills: everything timed is the runtime. Capture and plan stay real (toy-cheap) so routes have a plan.
    cfg = noop_loop(compose(TOY + ["loop.budgets.steps=400"]))
    for real in ("capture_observation", "build_plan", "select_subgoal"):
        cfg["loop"]["skills"][real]["fn"] = real
    with tempfile.TemporaryDirectory() as tmp:
        d_trace, s_trace = run(args.episodes, Path(tmp), cfg)
    d_bare, s_bare = run(args.episodes, None, cfg)

    print("== engine overhead (toy world, no-op skills; one run, same machine) ==")
    print(f"compile default loop          : {compile_s * 1e3:8.2f} ms (median of 20)")
    print(f"validate+compile whole config : {validate_s * 1e3:8.2f} ms (median of 20)")
    print(f"decisions/s, trace on         : {d_trace / s_trace:10.0f}  ({d_trace} decisions, {args.episodes} episodes)")
    print(f"decisions/s, trace off        : {d_bare / s_bare:10.0f}")
    print(f"per decision, trace on        : {s_trace / d_trace * 1e6:8.1f} us (guards + invalidation + context + trace + machine)")
    print(f"per decision, trace off       : {s_bare / d_bare * 1e6:8.1f} us")
    print(f"trace writing share           : {1 - (s_bare / d_bare) / (s_trace / d_trace):8.1%}")


if __name__ == "__main__":
    main()
