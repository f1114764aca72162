"""Success of a learned actor per task through the unchanged loop, on seeds disjoint from the training seeds.

    nice -n 10 .venv/bin/python benchmarks/learning_eval.py --checkpoint DIR/checkpoint \
        --tasks lift_brick put_box_in_zone --seeds 50 --start 100000 --variants default skip_on_budget \
        --out benchmarks/results/learning_features.md [--jobs 2]

Each episode is what ``esk run actor=learned actor.checkpoint=DIR task=T seed=S`` runs (rule scheduler, oracle
verifier, template planner, no privileged state for the actor). Variants are config overrides (``VARIANTS``);
calibrate on training seeds (``--start 0``: seeds < 100000 were collected for training) and report on 100000+.
Writes a markdown table (per task, per variant: successes, median env steps, agent failures by code and by the verb
of the subgoal they struck on, chunks, actor ms per chunk, wall s) and a JSON file next to it, rewritten after every
task so figures arrive as they come.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from collections import Counter
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("MUJOCO_GL", "egl")

from engine import build_loop, compose, load_all, validate_config

#: A spent chunk budget skips the subgoal (the loop moves on) instead of retrying it from scratch.
SKIP = "loop.skills.recover.params.strategies.budget_exhausted=skip"


def chunks(n: int) -> str:
    """``n`` chunks per subgoal."""
    return f"loop.budgets.chunks_per_subgoal={n}"


#: Skip a spent budget, 4 chunks per subgoal (model A's calibration).
SKIP4 = [SKIP, chunks(4)]
#: The oracle's tolerances widened (the defaults fit the expert's ~2 mm): conf/verifier/oracle_learned_suite.yaml,
#: the verifier of calibration=learned_suite; the oracle rows only.
TOL_WIDE = ["verifier=oracle_learned_suite"]
SKIP4_TOL_WIDE = [*SKIP4, *TOL_WIDE]
#: Loop settings a learned actor may need (calibrated on training seeds, never on evaluation seeds).
VARIANTS: dict[str, list[str]] = {
    "default": [],
    "skip_on_budget": [SKIP],
    "skip_on_budget_4": SKIP4,
    "skip_on_budget_8": [SKIP, chunks(8)],
    # half-length chunks (verified twice as often: a subgoal done mid-chunk wastes less time), same steps per subgoal
    "skip8_h8": [SKIP, chunks(8), "actor.horizon=8"],
    # skip_on_budget_4 with the oracle's tolerances widened
    "skip4_tol_wide": SKIP4_TOL_WIDE,
    # the same, and a missed grasp re-approaches (regrasp: approach..grasp again) instead of closing again in place
    "skip4_tol_wide_regrasp": [*SKIP4_TOL_WIDE, "+loop.skills.recover.params.strategies.grasp_failed=regrasp"],
    # the same, and a box released off its target is picked up again (approach..lower, then release) instead of
    # released again where it lies (the default's retry of a misplaced release cannot move the box)
    "skip4_tol_wide_replace": [*SKIP4_TOL_WIDE, "+loop.skills.recover.params.strategies.misplaced=regrasp"],
    # skip4_tol_wide with 6 chunks per subgoal; with half-length chunks and 8 per subgoal (same steps, verified twice as
    # often); with a spent budget retried from scratch instead of skipped
    "skip6_tol_wide": [SKIP, chunks(6), *TOL_WIDE],
    "skip8_h8_tol_wide": [SKIP, chunks(8), "actor.horizon=8", *TOL_WIDE],
    "retry4_tol_wide": [chunks(4), *TOL_WIDE],
    # the paper's four-way ablation (§5.5), each a config group; no_subtask takes --task-checkpoint (an actor
    # trained with learner.conditioning=task on the same data: the subgoal is neither shown nor learned)
    "full": ["ablation=full"],
    "no_verify": ["ablation=no_verify"],
    "no_subtask": ["ablation=no_subtask"],
    "one_chunk": ["ablation=one_chunk"],
    # conf/ablation/one_chunk.yaml sets `verifier.chunks: {}`, which Hydra *merges* into schedule.yaml's per-verb
    # table instead of clearing it, so `one_chunk` still gives approach 3 chunks, grasp 2…; this deletes the table
    "one_chunk_strict": ["ablation=one_chunk", "~verifier.chunks"],
    # the four-way ablation in the suite model's calibrated loop (skip4_tol_wide); the schedule verifier of w/o Verify
    # and one chunk has no tolerances, so those rows take the budget handling only. The same through esk:
    # `esk run +experiment=ablation_table actor=learned … calibration=learned_suite` (conf/calibration/), where the
    # ablation's own settings win: w/o Verify keeps its episode-wide chunk budget, while here (overrides come last)
    # SKIP4's 4 chunks per subgoal cap it too (reach_site 19/20 here, 13/20 there: benchmarks/results/learning.md)
    "full_cal": ["ablation=full", *SKIP4_TOL_WIDE],
    "no_verify_cal": ["ablation=no_verify", *SKIP4],
    "no_subtask_cal": ["ablation=no_subtask", *SKIP4_TOL_WIDE],
    "one_chunk_cal": ["ablation=one_chunk", *SKIP4],
}


def run_task(checkpoint: str, task: str, variant: str, seeds: range, extra: list[str]) -> dict[str, Any]:
    """Episodes of one task and variant; summary rows."""
    overrides = [f"task={task}", "actor=learned", f"actor.checkpoint={checkpoint}", *VARIANTS[variant], *extra]
    v = validate_config(compose(overrides))
    loop, comps = build_loop(v)
    rows = []
    t0 = time.perf_counter()
    try:
        for seed in seeds:
            rows.append(loop.run_episode(seed, episode=seed - seeds.start).to_summary())
    finally:
        comps.env.close()
    wall = time.perf_counter() - t0
    chunks = sum(r["chunks"] for r in rows)
    actor_s = sum(r["time_s"].get("actor", 0.0) for r in rows)
    fails: Counter[str] = Counter()
    where: Counter[str] = Counter()
    for r in rows:
        fails.update(r.get("failures_by_code", {}))
        where.update(r.get("failures_by_verb", {}))
    return {
        "task": task,
        "variant": variant,
        "episodes": len(rows),
        "successes": sum(bool(r["success"]) for r in rows),
        "seeds": [seeds.start, seeds.stop - 1],
        "median_env_steps": statistics.median(r["env_steps"] for r in rows),
        "median_steps_success": statistics.median([r["env_steps"] for r in rows if r["success"]] or [0]),
        "chunks": chunks,
        "actor_ms_per_chunk": round(1000 * actor_s / max(chunks, 1), 2),
        "failures": dict(fails.most_common(4)),
        "failures_by_verb": dict(where.most_common(4)),
        "wall_s": round(wall, 1),
    }


def _counts(counts: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in counts.items()) or "-"


def write(results: list[dict[str, Any]], out: Path, header: str) -> None:
    """Markdown table + JSON."""
    out.parent.mkdir(parents=True, exist_ok=True)
    lines = [
        header,
        "",
        "| task | variant | success | seeds | median env steps (successes) | agent failures (top) | on verb (top) | actor ms/chunk | wall s |",
        "|---|---|---:|---|---:|---|---|---:|---:|",
    ]
    for r in results:
        fails, where = _counts(r["failures"]), _counts(r.get("failures_by_verb", {}))
        lines.append(
            f"| {r['task']} | {r['variant']} | {r['successes']}/{r['episodes']} ({100 * r['successes'] / r['episodes']:.0f}%) | "
            f"{r['seeds'][0]}–{r['seeds'][1]} | {r['median_steps_success']:.0f} | {fails} | {where} | {r['actor_ms_per_chunk']} | {r['wall_s']} |"
        )
    by_variant: dict[str, list[float]] = {}
    for r in results:
        by_variant.setdefault(r["variant"], []).append(r["successes"] / r["episodes"])
    lines += ["", "| variant | macro success | tasks | min task |", "|---|---:|---:|---:|"]
    for variant, rates in by_variant.items():
        lines.append(f"| {variant} | {100 * sum(rates) / len(rates):.1f}% | {len(rates)} | {100 * min(rates):.0f}% |")
    out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    out.with_suffix(".json").write_text(json.dumps(results, indent=2) + "\n", encoding="utf-8")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--tasks", nargs="+", required=True)
    p.add_argument("--seeds", type=int, default=50)
    p.add_argument("--start", type=int, default=100000)
    p.add_argument("--variants", nargs="+", default=["default"], choices=sorted(VARIANTS))
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--note", default="", help="a line under the title (dataset, training)")
    p.add_argument("--override", nargs="*", default=[], help="extra config overrides for every run")
    p.add_argument("--task-checkpoint", default=None, help="the whole-task actor for the no_subtask variant")
    p.add_argument("--jobs", type=int, default=1, help="worker processes, one (task, variant) each at a time")
    args = p.parse_args()
    load_all()
    cfg = json.loads((Path(args.checkpoint) / "config.json").read_text())
    header = (
        f"# Learned actor ({cfg.get('kind')}) through the loop\n\ncheckpoint `{args.checkpoint}` (step {cfg.get('step')}, "
        f"{cfg.get('train_episodes')} training episodes, {cfg.get('train_frames')} frames, tasks {', '.join(cfg.get('tasks', []))}); "
        f"seeds {args.start}–{args.start + args.seeds - 1}. {args.note}\n\n`{' '.join(sys.argv)}`"
    )
    results: list[dict[str, Any]] = []
    if args.out.with_suffix(".json").exists():  # resume: keep what a killed run already measured
        results = [
            r for r in json.loads(args.out.with_suffix(".json").read_text()) if r["seeds"] == [args.start, args.start + args.seeds - 1]
        ]
    runs = [(t, v) for t in args.tasks for v in args.variants]
    todo = [(t, v) for t, v in runs if not any(r["task"] == t and r["variant"] == v for r in results)]
    seeds = range(args.start, args.start + args.seeds)

    def ckpt(variant: str) -> str:
        return args.task_checkpoint if variant.startswith("no_subtask") and args.task_checkpoint else args.checkpoint

    def done(r: dict[str, Any]) -> None:
        results.append(r)
        results.sort(key=lambda x: runs.index((x["task"], x["variant"])) if (x["task"], x["variant"]) in runs else len(runs))
        print(f"{r['task']} {r['variant']}: {r['successes']}/{r['episodes']} ({r['wall_s']}s)", flush=True)
        write(results, args.out, header)

    if args.jobs > 1:  # (task, variant) runs in worker processes, each written as it ends
        with ProcessPoolExecutor(args.jobs, mp_context=get_context("spawn"), initializer=load_all) as pool:
            for f in as_completed([pool.submit(run_task, ckpt(v), t, v, seeds, args.override) for t, v in todo]):
                done(f.result())
    else:
        for t, v in todo:
            done(run_task(ckpt(v), t, v, seeds, args.override))


if __name__ == "__main__":
    main()
