"""The full loop against bare stepping of the same env with the same action sequence, side by side.

    .venv/bin/python benchmarks/loop_vs_bare.py [--tasks lift_brick place_brick] [--seeds 5] [--vision]

For each episode: run the loop (scripted expert, oracle verifier, rule scheduler, trace written to a temp
dir, as `esk run` does) while recording every action that reaches the simulator; then reset the same env
to the same seed and step those actions with nothing else. Resets are excluded from both. Reported, as
medians over episodes measured in this one run:

- ``loop/bare``: everything the loop does (engine, observation capture, trace, expert, oracle) over stepping;
- ``runtime/bare``: (bare + the runtime alone) over bare — the runtime being the scheduler, guards, store and
  invalidation, events, context, trace and the phase table, including the runtime calls skills make (store
  writes, ``R_act``, chunk execution);
- ``+skills/bare``: the same plus the skills' own Python (building requests, reading the observation, the
  readiness checks — the registered callables' bodies, timed apart by :class:`SkillClock`): everything the loop
  does but the env, the actor, the verifier and the planner.

Per seed, ``--repeats`` loop/bare pairs alternate which of the two runs first; each loop episode writes its
own trace file (task, seed and repeat in the name).

``--trace full`` (default, as `esk run`) records artifact values; ``summary`` only summaries; ``off`` none.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from engine.app.config import compose, validate_config
from engine.app.runner import build_loop
from engine.plugins import load_all
from engine.record.trace import TraceWriter
from engine.runtime.episode import Episode

COMPONENTS = ("env", "actor", "verifier", "planner", "scheduler")


class SkillClock:
    """Times the skills' own Python: time inside each skill body, less the components it calls (timed by the
    loop's timers) and less the runtime calls it makes (``Episode.write`` and ``Episode.act``)."""

    def __init__(self, loop: Any) -> None:
        self.loop, self.own, self._runtime, self._depth = loop, 0.0, 0.0, 0
        for skill in loop.compiled.skills.values():
            object.__setattr__(skill, "fn", self._skill(skill.fn))
        self._originals = {name: getattr(Episode, name) for name in ("write", "act")}
        for name, method in self._originals.items():
            setattr(Episode, name, self._runtime_call(method))

    def close(self) -> None:
        """Put ``Episode`` back as it was (the next task's clock wraps the originals, not this clock's wrappers)."""
        for name, method in self._originals.items():
            setattr(Episode, name, method)

    def _components(self) -> float:
        timers = self.loop.timers
        return sum(timers.get(k, 0.0) for k in COMPONENTS)

    def _skill(self, fn: Any) -> Any:
        def timed(ctx: Any, **kw: Any) -> Any:
            c0, r0, t0 = self._components(), self._runtime, time.perf_counter()
            try:
                return fn(ctx, **kw)
            finally:
                self.own += time.perf_counter() - t0 - (self._components() - c0) - (self._runtime - r0)

        return timed

    def _runtime_call(self, method: Any) -> Any:
        def timed(episode: Any, *args: Any, **kw: Any) -> Any:
            self._depth += 1
            c0, t0 = self._components(), time.perf_counter()
            try:
                return method(episode, *args, **kw)
            finally:
                self._depth -= 1
                if self._depth == 0:
                    self._runtime += time.perf_counter() - t0 - (self._components() - c0)

        return timed


class Recording:
    """Wraps the env's step to keep the actions and time the stepping alone."""

    def __init__(self, env: Any) -> None:
        self.env, self.actions, self.step_s = env, [], 0.0
        self._step = env.step
        env.step = self.step

    def step(self, action: Any) -> None:
        self.actions.append(action.copy())
        t0 = time.perf_counter()
        self._step(action)
        self.step_s += time.perf_counter() - t0


def one(loop: Any, clock: SkillClock, env: Any, seed: int, trace_path: Path | None, trace: str, actions: list[Any]) -> dict[str, float]:
    """One loop episode (traced into ``trace_path``) timed against bare stepping of ``actions``, in that order."""
    rec = Recording(env)
    clock.own = 0.0
    writer = TraceWriter(trace_path, values=trace == "full") if trace_path is not None else None
    result = loop.run_episode(seed, observers=[writer] if writer else [])
    if writer:
        writer.close()
    env.step = rec._step
    reset_s = _time_reset(env, seed)
    loop_s = result.wall_s - reset_s
    t = result.timers
    python_s = loop_s - (t.get("env", 0.0) - reset_s) - t.get("actor", 0.0) - t.get("verifier", 0.0) - t.get("planner", 0.0)
    actions[:] = rec.actions
    return {
        "loop": loop_s,
        "python": python_s,
        "runtime": python_s - clock.own,
        "steps": len(rec.actions),
        "success": float(result.success),
    }


def bare(env: Any, seed: int, actions: list[Any]) -> float:
    """Seconds to step ``actions`` on the same env from the same reset (the reset not timed)."""
    env.reset(seed)
    t0 = time.perf_counter()
    for a in actions:
        env.step(a)
    return time.perf_counter() - t0


def _time_reset(env: Any, seed: int) -> float:
    t0 = time.perf_counter()
    env.reset(seed)
    return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="+", default=["lift_brick", "put_box_in_zone"])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--repeats", type=int, default=3, help="loop/bare pairs per seed, alternating which goes first")
    parser.add_argument("--vision", action="store_true")
    parser.add_argument(
        "--trace",
        choices=["full", "summary", "off"],
        default="full",
        help="full: values too (the default of esk run); summary: run.trace.values=false",
    )
    args = parser.parse_args()
    load_all()
    print(
        f"== loop vs bare stepping ({'vision' if args.vision else 'features'}, trace {args.trace}; medians over {args.seeds} seeds x {args.repeats} interleaved pairs; resets excluded) =="
    )
    print(
        f"{'task':18s} {'steps':>6s} {'bare ms':>9s} {'loop ms':>9s} {'loop/bare':>10s} {'runtime/bare':>13s} {'+skills/bare':>13s} {'success':>8s}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        for task in args.tasks:
            overrides = [f"task={task}"] + (["env.vision=true"] if args.vision else [])
            loop, c = build_loop(validate_config(compose(overrides)))
            clock = SkillClock(loop)
            loop.run_episode(10_000)  # warm-up: first-call costs are not the loop's
            rows = []
            for seed in range(args.seeds):
                actions: list[Any] = []
                for r in range(args.repeats):
                    path = Path(tmp) / task / f"s{seed}_r{r}.jsonl" if args.trace != "off" else None  # one name per task, seed, repeat
                    if r % 2 and actions:
                        b = bare(c.env, seed, actions)
                        row = one(loop, clock, c.env, seed, path, args.trace, actions)
                    else:
                        row = one(loop, clock, c.env, seed, path, args.trace, actions)
                        b = bare(c.env, seed, actions)
                    rows.append({**row, "bare": b})
            med = {k: statistics.median(r[k] for r in rows) for k in rows[0]}
            ratio = statistics.median(r["loop"] / r["bare"] for r in rows)
            runtime = statistics.median((r["bare"] + r["runtime"]) / r["bare"] for r in rows)
            python = statistics.median((r["bare"] + r["python"]) / r["bare"] for r in rows)
            wins = sum(r["success"] for r in rows) / args.repeats
            print(
                f"{task:18s} {med['steps']:6.0f} {med['bare'] * 1e3:9.1f} {med['loop'] * 1e3:9.1f} {ratio:9.3f}x {runtime:12.3f}x {python:12.3f}x {wins:4.0f}/{args.seeds}"
            )
            clock.close()
            c.env.close()


if __name__ == "__main__":
    main()
