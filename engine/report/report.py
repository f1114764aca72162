"""Aggregate a run or sweep dir (every ``summary.json`` under it) into a task × ablation report.

Terminal success alone hides why an agent fails, so next to the success table the report gives the
diagnostics the paper asks for: subgoal progress, blocked decisions by code, low-level failures by code,
verification errors (the verifier said finish, the evaluator said no), episodes the scheduler ended
because nothing was admissible, recoveries, infrastructure failures, and time split into env / actor /
verifier / scheduler / engine.

Episodes are de-duplicated by (config hash, seed), so a resumed or re-run sweep never counts one twice.
"""

from __future__ import annotations

import html
import json
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from engine.errors import EskError

#: Ablations in the paper's order; any others follow alphabetically.
ABLATION_ORDER = ("full", "no_verify", "no_subtask", "one_chunk")
TIME_PARTS = ("env", "actor", "verifier", "scheduler", "planner", "engine")
#: Summary fields naming the agent: where runs differ in one, the report keeps them in separate columns.
COMPONENTS = ("actor", "calibration", "verifier", "scheduler", "planner", "loop", "env")


@dataclass
class Cell:
    """All episodes of one (task, ablation)."""

    task: str
    ablation: str
    rows: dict[tuple[str, int], dict[str, Any]] = field(default_factory=dict)  # (config hash, seed) -> row
    runs: set[str] = field(default_factory=set)

    def add(self, run_dir: Path, summary: dict[str, Any]) -> None:
        """Fold in one run's episodes (a repeated (config, seed) replaces, never adds)."""
        self.runs.add(str(run_dir))
        for row in summary.get("episodes", []):
            self.rows[(summary.get("config_hash", ""), int(row["seed"]))] = {**row, "run_dir": str(run_dir)}

    def stats(self) -> dict[str, Any]:
        """Success and diagnostics of the cell."""
        rows = list(self.rows.values())
        n = len(rows)
        wins = sum(bool(r["success"]) for r in rows)
        progress = [r["subgoals_done"] / r["subgoals_total"] for r in rows if r.get("subgoals_total")]
        times: Counter[str] = Counter()
        for r in rows:
            times.update({k: v for k, v in r.get("time_s", {}).items() if k in TIME_PARTS})
        return {
            "episodes": n,
            "successes": wins,
            "success_rate": wins / n if n else 0.0,
            "subgoal_progress": sum(progress) / len(progress) if progress else 0.0,
            "mean_env_steps": sum(r["env_steps"] for r in rows) / n if n else 0.0,
            "mean_chunks": sum(r["chunks"] for r in rows) / n if n else 0.0,
            "recoveries": sum(r["recoveries"] for r in rows),
            "blocked": sum(r["blocked"] for r in rows),
            "blocked_by_code": _sum_counts(rows, "blocked_by_code"),
            "failures_by_code": _sum_counts(rows, "failures_by_code"),
            "failures_by_verb": _sum_counts(rows, "failures_by_verb"),
            "infra_failures": sum(r["infra_failures"] for r in rows),
            "infra_by_code": _sum_counts(rows, "infra_by_code"),
            "verification_errors": sum(1 for r in rows if r.get("reason") == "finish" and not r["success"]),
            "scheduler_stuck": sum(1 for r in rows if str(r.get("finish_reason", "")).startswith("stuck")),
            "time_s": {k: round(times[k], 3) for k in TIME_PARTS},
            "wall_s": round(sum(r["wall_s"] for r in rows), 3),
            "runs": len(self.runs),
            "failures_by_subgoal": dict(sorted(Counter(_subgoal(r) for r in rows if not r["success"]).items())),
            "failing": [_failing(r) for r in sorted(rows, key=lambda r: int(r["seed"])) if not r["success"]],
        }


def _subgoal(row: dict[str, Any]) -> str:
    failure = row.get("failure") or {}
    return failure.get("subgoal") or "(none)"


def _failing(row: dict[str, Any]) -> dict[str, Any]:
    """One failing episode: seed, reason, the subgoal and code that explain it, its trace (absolute)."""
    failure = row.get("failure") or {}
    trace = row.get("trace")
    return {
        "seed": int(row["seed"]),
        "episode": row.get("episode"),
        "reason": row.get("reason", ""),
        "subgoal": failure.get("subgoal"),
        "code": failure.get("code") or next(iter(row.get("failures_by_code") or {}), None),
        "words": failure.get("words", ""),
        "trace": str(Path(row["run_dir"]) / trace) if trace and row.get("run_dir") else None,
    }


def _sum_counts(rows: list[dict[str, Any]], key: str) -> dict[str, int]:
    total: Counter[str] = Counter()
    for r in rows:
        total.update(r.get(key, {}))
    return dict(sorted(total.items()))


def find_summaries(root: str | Path) -> list[Path]:
    """Every summary.json under a run or sweep dir (not those of a report written into it)."""
    root = Path(root)
    if not root.is_dir():
        raise EskError(f"{root}: no such run or sweep directory")
    found = sorted(p for p in root.rglob("summary.json") if "report" not in p.relative_to(root).parts)
    if not found:
        raise EskError(f"{root}: no summary.json below it (is it a run or sweep dir of `esk run`?)")
    return found


def as_roots(roots: str | Path | Sequence[str | Path]) -> list[Path]:
    """One run or sweep dir, or several (``esk report A B``), as a list."""
    return [Path(roots)] if isinstance(roots, (str, Path)) else [Path(r) for r in roots]


def root_labels(roots: Sequence[Path]) -> list[str]:
    """A short name per dir for columns and page names: its name, or the path as given where names repeat."""
    names = [r.name or str(r) for r in roots]
    return names if len(set(names)) == len(names) else [str(r) for r in roots]


def collect(roots: str | Path | Sequence[str | Path]) -> dict[tuple[str, str], Cell]:
    """Cells keyed by (task, column). The column is the ablation, followed by the components that tell apart the
    runs of that ablation (``full · actor=learned`` beside ``full · actor=expert``), so runs of different agents
    are compared side by side and never pooled; with several dirs whose runs those leave in one column, the
    dir's name follows too."""
    dirs = as_roots(roots)
    summaries = []
    for index, root in enumerate(dirs):
        for path in find_summaries(root):
            try:
                summaries.append((index, path, json.loads(path.read_text(encoding="utf-8"))))
            except (OSError, json.JSONDecodeError) as e:
                raise EskError(f"{path}: unreadable summary ({e})") from e
    varying = _varying([s for _, _, s in summaries])
    columns = [" · ".join([s.get("ablation", "full"), *(f"{k}={s.get(k) or 'none'}" for k in varying)]) for _, _, s in summaries]
    by_column: dict[str, set[int]] = {}
    for (index, _, _), column in zip(summaries, columns, strict=True):
        by_column.setdefault(column, set()).add(index)
    if any(len(found) > 1 for found in by_column.values()):
        labels = root_labels(dirs)
        columns = [f"{c} · {labels[index]}" for (index, _, _), c in zip(summaries, columns, strict=True)]
    cells: dict[tuple[str, str], Cell] = {}
    for (_, path, summary), column in zip(summaries, columns, strict=True):
        key = (summary.get("task", "?"), column)
        cells.setdefault(key, Cell(*key)).add(path.parent, summary)
    return cells


def _varying(summaries: list[dict[str, Any]]) -> list[str]:
    """The components that split the runs of some ablation, each one only where those before it do not already
    (the expert's sweep judges w/o Verify with another verifier than Full: that is the ablation, not a column)."""
    varying: list[str] = []
    for k in COMPONENTS:
        groups: dict[tuple[str, ...], set[str]] = {}
        for s in summaries:
            key = (str(s.get("ablation", "full")), *(str(s.get(c, "")) for c in varying))
            groups.setdefault(key, set()).add(str(s.get(k, "")))
        if any(len(values) > 1 for values in groups.values()):
            varying.append(k)
    return varying


def _ordered(names: set[str]) -> list[str]:
    """Columns in the paper's ablation order (others after), then by the components that tell them apart."""
    rank = {a: i for i, a in enumerate(ABLATION_ORDER)}
    return sorted(names, key=lambda n: (rank.get(n.split(" · ")[0], len(rank)), n))


def build_report(roots: str | Path | Sequence[str | Path]) -> dict[str, Any]:
    """The report as JSON: cells, macro averages per column, diagnostics totals (one dir, or several side by side)."""
    dirs = as_roots(roots)
    cells = collect(dirs)
    tasks = sorted({t for t, _ in cells})
    ablations = _ordered({a for _, a in cells})
    table = {t: {a: cells[(t, a)].stats() for a in ablations if (t, a) in cells} for t in tasks}
    macro = {}
    for a in ablations:
        rates = [table[t][a]["success_rate"] for t in tasks if a in table[t]]
        macro[a] = sum(rates) / len(rates) if rates else 0.0
    totals = {a: _totals([table[t][a] for t in tasks if a in table[t]]) for a in ablations}
    root = " + ".join(str(d) for d in dirs)
    return {
        "root": root,
        "roots": [str(d) for d in dirs],
        "tasks": tasks,
        "ablations": ablations,
        "cells": table,
        "macro": macro,
        "totals": totals,
    }


def _totals(stats: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {"episodes": sum(s["episodes"] for s in stats), "successes": sum(s["successes"] for s in stats)}
    for key in ("recoveries", "blocked", "infra_failures", "verification_errors", "scheduler_stuck"):
        out[key] = sum(s[key] for s in stats)
    for key in ("blocked_by_code", "failures_by_code", "failures_by_verb", "infra_by_code", "failures_by_subgoal"):
        c: Counter[str] = Counter()
        for s in stats:
            c.update(s[key])
        out[key] = dict(sorted(c.items()))
    times: Counter[str] = Counter()
    for s in stats:
        times.update(s["time_s"])
    out["time_s"] = {k: round(times[k], 3) for k in TIME_PARTS}
    progress = [s["subgoal_progress"] for s in stats]
    out["subgoal_progress"] = sum(progress) / len(progress) if progress else 0.0
    return out


def to_markdown(report: dict[str, Any]) -> str:
    """report.md: the success table with macro averages, then the diagnostics."""
    abl = report["ablations"]
    lines = [f"# Report: {report['root']}", "", "## Success rate (%) by task and ablation", ""]
    lines.append("| task | " + " | ".join(abl) + " |")
    lines.append("|---|" + "---:|" * len(abl))
    for t in report["tasks"]:
        cells = report["cells"][t]
        lines.append(f"| {t} | " + " | ".join(_pct(cells.get(a)) for a in abl) + " |")
    lines.append("| **macro avg.** | " + " | ".join(f"**{100 * report['macro'][a]:.1f}**" for a in abl) + " |")
    lines += _task_sets_note(report)
    lines += ["", "## Diagnostics (all tasks)", ""]
    lines.append(
        "| ablation | episodes | subgoal progress | recoveries | blocked | verification errors | scheduler stuck | infra failures | failures by code | blocked by code |"
    )
    lines.append("|---|---:|---:|---:|---:|---:|---:|---:|---|---|")
    for a in abl:
        tot = report["totals"][a]
        lines.append(
            f"| {a} | {tot['episodes']} | {100 * tot['subgoal_progress']:.1f}% | {tot['recoveries']} | {tot['blocked']} | {tot['verification_errors']} | {tot['scheduler_stuck']} | "
            f"{tot['infra_failures']} | {_codes(tot['failures_by_code'])} | {_codes(tot['blocked_by_code'])} |"
        )
    by_verb = {a: report["totals"][a].get("failures_by_verb") or {} for a in abl}
    if any(by_verb.values()):  # where the agent failures struck: the verb of the subgoal active at each
        lines += ["", "## Agent failures by verb (all tasks, most first)", "", "| ablation | failures |", "|---|---|"]
        for a in abl:
            top = dict(sorted(by_verb[a].items(), key=lambda kv: (-kv[1], kv[0]))[:8])
            lines.append(f"| {a} | {_codes(top)} |")
    lines += [
        "",
        "## Time (s, summed over episodes)",
        "",
        "| ablation | " + " | ".join(TIME_PARTS) + " |",
        "|---|" + "---:|" * len(TIME_PARTS),
    ]
    for a in abl:
        times = report["totals"][a]["time_s"]
        lines.append(f"| {a} | " + " | ".join(f"{times[k]:.2f}" for k in TIME_PARTS) + " |")
    lines += _failing_md(report)
    return "\n".join(lines) + "\n"


def _task_sets_note(report: dict[str, Any]) -> list[str]:
    """A warning under the table when its columns average over different tasks (a table of 13 beside one of 11)."""
    covered = {a: frozenset(t for t in report["tasks"] if a in report["cells"][t]) for a in report["ablations"]}
    if len(set(covered.values())) <= 1:
        return []
    listed = ", ".join(f"{a} {len(tasks)}" for a, tasks in covered.items())
    return ["", f"The columns cover different tasks (tasks per column: {listed}): compare macro averages over the same tasks."]


def to_html(report: dict[str, Any]) -> str:
    """report.html: the success table (every column side by side) with macro averages; every string escaped."""
    e = html.escape
    abl = report["ablations"]
    head = "".join(f"<th>{e(a)}</th>" for a in abl)
    rows = [
        f"<tr><td>{e(t)}</td>" + "".join(f"<td>{e(_pct(report['cells'][t].get(a)))}</td>" for a in abl) + "</tr>" for t in report["tasks"]
    ]
    macro = "".join(f"<td><b>{100 * report['macro'][a]:.1f}</b></td>" for a in abl)
    note = "".join(f"<p>{e(line)}</p>" for line in _task_sets_note(report) if line)
    return (
        f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>report — {e(report['root'])}</title><style>{_STYLE}</style>"
        f"</head><body><h1>Report: {e(report['root'])}</h1><h2>Success rate (%) by task and ablation</h2>"
        f"<table id='success'><thead><tr><th>task</th>{head}</tr></thead><tbody>{''.join(rows)}"
        f"<tr><td><b>macro avg.</b></td>{macro}</tr></tbody></table>{note}"
        "<p><a href='report.md'>report.md</a> (diagnostics, time, failing episodes) · <a href='episodes/index.html'>episodes</a></p>"
        "</body></html>\n"
    )


_STYLE = "body{font:14px/1.4 system-ui,sans-serif;margin:1.5em}table{border-collapse:collapse}td,th{border-bottom:1px solid #ddd;padding:3px 10px;text-align:right}td:first-child,th:first-child{text-align:left}"


def _failing_md(report: dict[str, Any]) -> list[str]:
    """Per task, the failing seeds with reason, subgoal, failure and a link to the episode page."""
    lines = ["", "## Failing episodes", ""]
    pages = report.get("pages", {})
    any_failing = False
    for t in report["tasks"]:
        rows = [(a, f) for a in report["ablations"] if a in report["cells"][t] for f in report["cells"][t][a]["failing"]]
        if not rows:
            continue
        any_failing = True
        lines += [f"### {t}", "", "| ablation | seed | reason | failing subgoal | failure | why | page |", "|---|---:|---|---|---|---|---|"]
        for a, f in rows:
            page = pages.get(f["trace"] or "")
            link = f"[episode page](episodes/{page})" if page else "–"
            lines.append(
                f"| {a} | {f['seed']} | {f['reason']} | {f['subgoal'] or '–'} | {f['code'] or '–'} | {_cell(f['words'])} | {link} |"
            )
        lines.append("")
    if not any_failing:
        lines.append("No episode failed.")
    return lines


def _cell(text: str) -> str:
    return (text or "–").replace("|", "\\|").replace("\n", " ")


def _pct(stats: dict[str, Any] | None) -> str:
    return "–" if stats is None else f"{100 * stats['success_rate']:.0f} (n={stats['episodes']})"


def _codes(counts: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in counts.items()) or "–"
