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
    if "extra_sft_wall_s" in r:
        out.append(f"Extra SFT arm (collection + training + evaluation): {r['extra_sft_wall_s']} s; whole run {r['wall_s']} s.")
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


def verifier_data(path: Path) -> list[str]:
    r = json.loads(path.read_text())
    n = sum(r["test_tasks"].values())
    out = [f"### Learned verifiers on common test traces ({n} calls, {len(r['test_tasks'])} tasks; `{Path(r['test']).name}`)", ""]
    verdicts = sorted({v for e in r["verifiers"].values() for v in e["test"]["per_verdict"]})
    out += [
        "| verifier | train / held-out calls | held-out accuracy (own split) | test accuracy | " + " | ".join(verdicts) + " |",
        "|---|---|---|---|" + "---|" * len(verdicts),
    ]
    for name, e in r["verifiers"].items():
        t, pv = e["training"], e["test"]["per_verdict"]
        cells = [f"{pct(pv[v]['accuracy'])} ({pv[v]['calls']})" if v in pv else "–" for v in verdicts]
        out.append(
            f"| {name} | {t['train_samples']} / {t['eval_samples']} | {pct(e['training_held_out']['accuracy'])} | {pct(e['test']['accuracy'])} | "
            + " | ".join(cells)
            + " |"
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


def budgets(path: Path) -> list[str]:
    r = json.loads(path.read_text())
    out = [
        "### Planner-set chunk budgets and the learned planner (evaluation seeds 100000–100019, 20 episodes per cell)",
        "",
        "| task | condition | planner | success | mean env steps | mean chunks | recoveries / episode | budget spent / episode | ends |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    conds, arms = ["clean", "drop", "slow"], ["static", "demo budgets", "learned planner"]
    rows = [k.split("|") for k in r["cells"] if len(k.split("|")) == 3]
    rows.sort(
        key=lambda p: (
            r["tasks"].index(p[0]) if p[0] in r["tasks"] else 99,
            conds.index(p[1]) if p[1] in conds else 9,
            arms.index(p[2]) if p[2] in arms else 9,
        )
    )
    for task, cond, arm in rows:
        c = r["cells"][f"{task}|{cond}|{arm}"]
        ends = ", ".join(f"{k} {v}" for k, v in c["reasons"].items())
        out.append(
            f"| {task} | {cond} | {arm} | {pct(c['success'])} | {c['mean_env_steps']:.1f} | {c['mean_chunks']:.1f} | {c['recoveries']:.2f} | {c['budget_exhausted']:.2f} | {ends} |"
        )
    out += ["", "Chunk budgets per verb from the demonstrations (95th percentile of the chunks spent + 1; loop default 6):", ""]
    for world, w in r["worlds"].items():
        m = w["training"]
        out.append(
            f"- {world} ({', '.join(w['tasks'])}; {r['demos_per_task']} clean demonstrations per task, seeds 0–{r['demos_per_task'] - 1}): "
            f"{m['budgets']}. Learned planner: {m['parameters']} parameters, {m['steps']} steps in {m['train_s']} s; "
            f"plan exact-match train {pct(m['train'].get('plan_exact'))}, held-out demonstrations {pct(m['eval'].get('plan_exact'))} "
            f"({m['eval_episodes']} episodes; with budgets {pct(m['eval'].get('plan_and_budgets_exact'))})"
        )
    out += ["", "Learned planner on the planner calls of the evaluation traces (seeds 100000+, inputs as deployed):", ""]
    for key, c in r["cells"].items():
        if key.endswith("|plan_match"):
            out.append(
                f"- {key.split('|')[0]}: plan exact {pct(c['plan_exact'])}, plan and budgets exact {pct(c['plan_and_budgets_exact'])} ({c['calls']} calls)"
            )
    return out


def vision(path: Path) -> list[str]:
    r = json.loads(path.read_text())
    out = [
        f"### Learned verifier with the camera image ({r['task']}, {' '.join(r['overrides'][1:])}; {r['seeds']})",
        "",
        "| verifier | inputs | held-out accuracy vs oracle (calls) | closed-loop success, mean env steps | parameters | training |",
        "|---|---|---|---|---|---|",
    ]
    names = {"image": "camera image (CNN keypoints) + readings + subgoal words", "blind": "readings + subgoal words (no image, no poses)"}
    for arm in ("image", "blind"):
        if arm not in r:
            continue
        a, m, c = r[arm], r[arm]["training"], r[arm]["closed_loop"]
        out.append(
            f"| {arm} | {names[arm]} | {pct(a['eval_accuracy'])} ({a['eval_calls']}) | {pct(c['success'])}, {c['mean_env_steps']:.0f} | "
            f"{m['parameters']} | {m['steps']} steps, {m['train_s']} s, {m['train_samples']} train / {m['eval_samples']} held-out calls |"
        )
    if "oracle_closed_loop" in r:
        c = r["oracle_closed_loop"]
        out.append(f"| oracle | privileged state | – | {pct(c['success'])}, {c['mean_env_steps']:.0f} | – | – |")
    out += ["", "Confusion on the evaluation traces (true → predicted: count):", ""]
    for arm in ("image", "blind"):
        if arm in r:
            conf = r[arm]["eval_confusion"]
            out.append(
                f"- {arm}: " + "; ".join(f"{a} → " + ", ".join(f"{b}: {n}" for b, n in sorted(p.items())) for a, p in sorted(conf.items()))
            )
    return out


def sequence(path: Path) -> list[str]:
    r = json.loads(path.read_text())
    out = [
        "### The scheduler as a sequence model over Ψ (GRU over Ψ's tokens) vs the MLP (evaluation seeds 100000–100019, dropped objects)",
        "",
        "| task | scheduler | agreement with rule unmasked / masked (decisions) | invalid unmasked / masked (offline) | closed loop masked | closed loop unmasked (blocked by code) |",
        "|---|---|---|---|---|---|",
    ]
    for key, c in r["cells"].items():
        parts = key.split("|")
        if len(parts) != 2:
            continue
        o, cm, cu = c["offline"], c["masked"], c["unmasked"]
        out.append(
            f"| {parts[0]} | {parts[1]} | {pct(o.get('agreement_unmasked'))} / {pct(o.get('agreement_masked'))} ({c['decisions']}) "
            f"| {pct(o.get('invalid_unmasked'))} / {pct(o.get('invalid_masked'))} | {pct(cm['success'])}, {cm['mean_env_steps']:.0f} steps "
            f"| {pct(cu['success'])}, {cu['mean_env_steps']:.0f} steps ({cu['blocked_codes'] or 'none'}) |"
        )
    out += ["", "Training (seed 0):", ""]
    for key, c in r["cells"].items():
        if key.endswith("|training"):
            world, arm, _ = key.split("|")
            out.append(
                f"- {world} {arm}: {c['train_decisions']} train / {c['eval_decisions']} held-out decisions, {c['negatives']} blocked negatives, "
                f"{c['parameters']} parameters, {c['train_s']} s; held-out agreement unmasked {pct(c['eval'].get('agreement_unmasked'))}"
            )
    return out


def learned_layer(path: Path) -> list[str]:
    r = json.loads(path.read_text())
    out = [
        f"### The agentic layer all learned, expert actor (seeds {r['seeds'][0]}–{r['seeds'][-1]}, {r['faults']}; 20 episodes per row)",
        "",
        "| task | components | success | mean env steps | blocked |",
        "|---|---|---|---|---|",
    ]
    for key, e in r["rows"].items():
        task, name = key.split("|", 1)
        out.append(f"| {task} | {name} | {pct(e['success'])} | {e['mean_env_steps']:.0f} | {e['blocked']} |")
    out += ["", "Verifiers trained for it (features, seed 0, shipped config):", ""]
    for world, v in r["verifiers"].items():
        out.append(
            f"- {world}: {v['train_samples']} train / {v['eval_samples']} held-out calls, held-out accuracy {pct(v['eval_accuracy'])}, "
            f"{v['parameters']} parameters"
        )
    return out


def main() -> None:
    lines: list[str] = []
    for name, fn in (
        ("agentic_components.json", components),
        ("agentic_grpo.json", grpo),
        ("agentic_grpo_episode_penalty_only.json", grpo),
        ("agentic_grpo_lift.json", grpo),
        ("agentic_verifier_data.json", verifier_data),
        ("agentic_all_learned.json", all_learned),
        ("agentic_budgets.json", budgets),
        ("agentic_vision.json", vision),
        ("agentic_sequence.json", sequence),
        ("agentic_learned_layer.json", learned_layer),
    ):
        if (RESULTS / name).is_file():
            lines += [*fn(RESULTS / name), ""]
    print("\n".join(lines))


if __name__ == "__main__":
    main()
