"""Engine overhead: compile time, decisions per second with no-op skills, per-decision cost by part.

    .venv/bin/python benchmarks/engine_overhead.py [--episodes 40] [--repeats 7]

Every figure is measured in this one run, side by side, on the toy world (no simulator): the skills are
the library's ``noop``/``scripted`` doubles, so what is timed is the runtime itself — guards, admissible
sets, invalidation, the context builder, the trace writer and the ``transitions`` machine. The variants
(no trace, full trace, summaries only, full trace by the previous writer of ``benchmarks/legacy_trace.py``)
are interleaved, in alternating order, ``--repeats`` times; medians per decision are printed.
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

from benchmarks.legacy_trace import LegacyTraceWriter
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
    for skill in loop["skills"].values():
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


def run(
    episodes: int, trace_dir: Path | None, cfg: dict[str, Any], writer_cls: Any = TraceWriter, values: bool = True
) -> tuple[int, float, float]:
    """Decisions, wall and CPU seconds for ``episodes`` toy episodes, each traced by ``writer_cls`` into ``trace_dir``."""
    from policies.planners import TemplatePlanner

    v = validate_config(cfg)
    env = ToyEnv(v.task)
    loop = AgentLoop(v.compiled, env, RuleScheduler(v.compiled), planner=TemplatePlanner())
    decisions = 0
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(episodes):
        writer = writer_cls(trace_dir / f"e{i}.jsonl", values=values) if trace_dir is not None else None
        r = loop.run_episode(i, observers=[writer] if writer else [])
        if writer:
            writer.close()
        decisions += r.stats["decisions"]
    return decisions, time.perf_counter() - t0, time.process_time() - c0


VARIANTS = ("trace off", "trace full", "trace summaries", "trace full, old writer")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=40, help="episodes per sample")
    parser.add_argument("--repeats", type=int, default=7, help="samples per variant, interleaved")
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
    per_decision: dict[str, list[float]] = {name: [] for name in VARIANTS}
    cpu: dict[str, list[float]] = {name: [] for name in VARIANTS}
    decisions = 0
    with tempfile.TemporaryDirectory() as tmp:
        run(3, Path(tmp), cfg)  # warm-up: first-call costs belong to no variant
        for r in range(args.repeats):
            order = VARIANTS if r % 2 == 0 else tuple(reversed(VARIANTS))  # interleaved, alternating order
            for name in order:
                trace_dir = None if name == "trace off" else Path(tmp) / f"{r}-{VARIANTS.index(name)}"
                writer = LegacyTraceWriter if "old" in name else TraceWriter
                decisions, seconds, cpu_s = run(args.episodes, trace_dir, cfg, writer, values=name != "trace summaries")
                per_decision[name].append(seconds / decisions * 1e6)
                cpu[name].append(cpu_s / decisions * 1e6)
    med = {name: statistics.median(xs) for name, xs in per_decision.items()}
    med_cpu = {name: statistics.median(xs) for name, xs in cpu.items()}

    print(f"== engine overhead (toy world, no-op skills; {args.repeats} interleaved samples of {args.episodes} episodes, medians) ==")
    print(f"compile default loop          : {compile_s * 1e3:8.2f} ms (median of 20)")
    print(f"validate+compile whole config : {validate_s * 1e3:8.2f} ms (median of 20)")
    print(f"decisions per sample          : {decisions:8d}")
    print(f"{'per decision':36s}{'wall us':>9s} {'(min-max)':>15s} {'CPU us':>8s}")
    for name in VARIANTS:
        spread = f"({min(per_decision[name]):.1f}-{max(per_decision[name]):.1f})"
        print(f"  {name:34s}{med[name]:9.1f} {spread:>15s} {med_cpu[name]:8.1f}")
    for label, m in (("wall", med), ("CPU", med_cpu)):
        print(
            f"trace writer, full values, {label:4s}: {m['trace full'] - m['trace off']:8.1f} us per decision (old writer: {m['trace full, old writer'] - m['trace off']:.1f})"
        )


if __name__ == "__main__":
    main()
