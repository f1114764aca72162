"""Tables for ``benchmarks/results/agentic.md`` from the JSON the agentic benchmarks wrote.

.venv/bin/python benchmarks/agentic_report.py   # prints markdown; the closing note pastes it with its context
"""

from __future__ import annotations

import json
from pathlib import Path

RESULTS = Path(__file__).resolve().parent / "results"


def pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.1f}%"


def components(path: Path) -> list[str]:
    r = json.loads(path.read_text())
    out = ["### Learned verifier and scheduler, per task (evaluation seeds 100000+, dropped-object faults)", ""]
    out.append(
        "| task | verifier accuracy vs oracle (calls) | scheduler agreement with rule, unmasked / masked (decisions) | invalid rate unmasked / masked (offline) |"
    )
    out.append("|---|---|---|---|")
    tasks = [t for t in r["tasks"] if t in r]
    for t in tasks:
        row = r[t]
        s = row["scheduler_offline"]
        out.append(
            f"| {t} | {pct(row['verifier_accuracy'])} ({row['verifier_eval_calls']}) | {pct(s.get('agreement_unmasked'))} / {pct(s.get('agreement_masked'))} ({row['scheduler_eval_decisions']}) "
            f"| {pct(s.get('invalid_unmasked'))} / {pct(s.get('invalid_masked'))} |"
        )
    out += ["", "Verifier confusion on the evaluation traces (true → predicted: count):", ""]
    for t in tasks:
        out.append(
            f"- {t}: "
            + "; ".join(
                f"{a} → " + ", ".join(f"{b}: {n}" for b, n in sorted(p.items())) for a, p in sorted(r[t]["verifier_confusion"].items())
            )
        )
    out += ["", "Closed loop (20 episodes per cell, seeds 100000–100019; expert actor, template planner):", ""]
    out.append(
        "| task | oracle + rule | learned verifier | learned scheduler (masked) | learned scheduler (unmasked) | both learned | blocked (unmasked), by code |"
    )
    out.append("|---|---|---|---|---|---|---|")
    for t in tasks:
        c = r[t]["closed_loop"]

        def cell(k: str, c: dict = c) -> str:
            return f"{pct(c[k]['success'])}, {c[k]['mean_env_steps']:.0f} steps"

        codes = c["learned_scheduler_unmasked"]["blocked_codes"] or {}
        masked_codes = c["learned_scheduler_masked"]["blocked_codes"] or {}
        out.append(
            f"| {t} | {cell('oracle_rule')} | {cell('learned_verifier')} | {cell('learned_scheduler_masked')} | {cell('learned_scheduler_unmasked')} "
            f"| {cell('learned_verifier_and_scheduler')} | {codes or 'none'} (masked: {masked_codes or 'none'}) |"
        )
    out += ["", "Training (one model per world, seed 0):", ""]
    for world in ("toy", "dm_control"):
        tr = r.get(f"{world}_training")
        if not tr:
            continue
        v, s = tr["verifier"], tr["scheduler"]
        out.append(
            f"- {world}: verifier {v['train_samples']} train / {v['eval_samples']} held-out calls ({v['train_episodes']}/{v['eval_episodes']} episodes), "
            f"{v['steps']} steps in {v['train_s']} s, {v['parameters']} parameters, classes {v['classes']}, held-out accuracy {pct(v['eval_accuracy'])}; "
            f"scheduler {s['train_decisions']} train / {s['eval_decisions']} held-out decisions, {s['negatives']} blocked negatives {s['negative_codes']}, "
            f"{s['steps']} steps in {s['train_s']} s, {s['parameters']} parameters"
        )
    return out


def grpo(path: Path) -> list[str]:
    r = json.loads(path.read_text())
    variant = "" if path.stem == "agentic_grpo" else f" — {path.stem.removeprefix('agentic_grpo_').replace('_', ' ')}"
    out = [f"### GRPO vs extra SFT{variant} ({r['world']})", ""]
    out.append(
        f"Weak SFT: {r['weak_sft']['episodes']} clean rule-scheduler episodes, {r['weak_sft']['steps']} steps ({r['weak_sft']['train_s']} s). "
    )
    g = r["grpo"]
    out.append(
        f"GRPO: {g['groups']} seeds × M={g['group_size']} rollouts per iteration (training seeds {g['seeds'][0]}–{g['seeds'][-1]}), "
        f"{g['epochs']} epochs, lr {g['lr']}, clip {g['clip']}, KL β {g['kl']}, rollouts unmasked, blocked penalty {g['blocked_penalty']} × blocked share, per-decision advantage penalty {g.get('blocked_advantage', 0.0)}; "
        f"{g['rollout_episodes']} rollout episodes in {g['wall_s']} s. Rule scheduler on the same seeds: success {pct(r['rule_scheduler']['success'])}."
    )
    out += [
        "",
        "| arm | iteration | episodes | success greedy unmasked | greedy masked | sampled | invalid greedy unmasked | invalid sampled |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, rows in (("GRPO", r["grpo_curve"]), ("extra SFT", r["extra_sft_curve"])):
        for row in rows:
            out.append(
                f"| {name} | {row['iteration']} | {row['episodes']} | {pct(row['success_unmasked'])} | {pct(row['success_masked'])} | {pct(row.get('success_sampled'))} "
                f"| {pct(row['invalid_unmasked'])} | {pct(row.get('invalid_sampled'))} |"
            )
    return out


def all_learned(path: Path) -> list[str]:
    r = json.loads(path.read_text())
    out = [f"### All components learned ({r['seeds'][0]}–{r['seeds'][-1]}, no faults; actor {r['actor']})", ""]
    out += ["| task | components | success | mean env steps | blocked |", "|---|---|---|---|---|"]
    for task, rows in r.items():
        if not isinstance(rows, dict) or task in ("actor", "models"):
            continue
        for name, e in rows.items():
            out.append(f"| {task} | {name} | {pct(e['success'])} ({e['episodes']} episodes) | {e['mean_env_steps']:.0f} | {e['blocked']} |")
    return out


def main() -> None:
    lines: list[str] = []
    for name, fn in (
        ("agentic_components.json", components),
        ("agentic_grpo.json", grpo),
        ("agentic_grpo_episode_penalty_only.json", grpo),
        ("agentic_all_learned.json", all_learned),
    ):
        if (RESULTS / name).is_file():
            lines += [*fn(RESULTS / name), ""]
    print("\n".join(lines))


if __name__ == "__main__":
    main()
