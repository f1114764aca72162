"""PNG plots of a report (matplotlib, Agg backend), the ones a person looks at first:

- ``success_by_task.png`` — success per task × ablation as a heatmap, every cell labelled with its value;
- ``success_by_ablation.png`` — macro success per ablation, bars labelled;
- ``time_breakdown.png`` — seconds per episode split into env / actor / verifier / …, stacked, legend beside;
- ``failures_by_code.png`` and ``failures_by_subgoal.png`` — what failed, and where.

Titles are short and every figure is sized from its labels, so nothing is cut off.
"""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

from engine.report.report import TIME_PARTS

#: One colour per time part, the same in every figure.
TIME_COLOURS = {
    "env": "#4a78b5",
    "actor": "#c9842b",
    "verifier": "#3b7d4f",
    "scheduler": "#9a5ba8",
    "planner": "#7f7f7f",
    "engine": "#d65f5f",
}


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=110, bbox_inches="tight")  # the bounding box grows to every label and legend
    _pyplot().close(fig)
    return path


def write_plots(report: dict[str, Any], out_dir: Path) -> list[Path]:
    """Write the plots into ``out_dir``; return their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    return [
        _by_ablation(report, out_dir / "success_by_ablation.png"),
        _heatmap(report, out_dir / "success_by_task.png"),
        _time(report, out_dir / "time_breakdown.png"),
        _counts(_failures(report, "failures_by_code"), "Failures by code", "failures", out_dir / "failures_by_code.png"),
        _counts(_failures(report, "failures_by_subgoal"), "Failed episodes by subgoal", "episodes", out_dir / "failures_by_subgoal.png"),
    ]


def _by_ablation(report: dict[str, Any], path: Path) -> Path:
    plt = _pyplot()
    abl = report["ablations"]
    fig, ax = plt.subplots(figsize=(1.8 + 1.1 * len(abl), 3.2))
    values = [100 * report["macro"][a] for a in abl]
    bars = ax.bar(abl, values, color="#4a78b5")
    ax.bar_label(bars, fmt="%.1f")
    ax.set_ylim(0, 110)
    ax.set_ylabel("macro success (%)")
    ax.set_title(f"Success by ablation\n({len(report['tasks'])} tasks)", fontsize=10)
    ax.tick_params(axis="x", rotation=20)
    return _save(fig, path)


def _heatmap(report: dict[str, Any], path: Path) -> Path:
    plt = _pyplot()
    tasks, abl = report["tasks"], report["ablations"]
    grid = [[100 * report["cells"][t][a]["success_rate"] if a in report["cells"][t] else float("nan") for a in abl] for t in tasks]
    fig, ax = plt.subplots(figsize=(2.2 + 1.2 * len(abl), 1.2 + 0.42 * len(tasks)))
    image = ax.imshow(grid, cmap="RdYlGn", vmin=0, vmax=100, aspect="auto")
    for i, t in enumerate(tasks):
        for j, a in enumerate(abl):
            cell = report["cells"][t].get(a)
            text = "–" if cell is None else f"{100 * cell['success_rate']:.0f}%\n(n={cell['episodes']})"
            ax.text(j, i, text, ha="center", va="center", fontsize=8)
    ax.set_xticks(range(len(abl)), abl, rotation=20, ha="right")
    ax.set_yticks(range(len(tasks)), tasks)
    ax.set_title("Success (%) per task and ablation", fontsize=10)
    fig.colorbar(image, ax=ax, fraction=0.04, pad=0.02, label="success (%)")
    return _save(fig, path)


def _time(report: dict[str, Any], path: Path) -> Path:
    plt = _pyplot()
    abl = report["ablations"]
    fig, ax = plt.subplots(figsize=(2.0 + 1.0 * len(abl), 3.2))
    bottom = [0.0] * len(abl)
    for part in TIME_PARTS:
        per_episode = [report["totals"][a]["time_s"][part] / max(1, report["totals"][a]["episodes"]) for a in abl]
        ax.bar(abl, per_episode, bottom=bottom, label=part, color=TIME_COLOURS.get(part))
        bottom = [b + v for b, v in zip(bottom, per_episode, strict=True)]
    ax.set_ylabel("seconds per episode")
    ax.set_title("Where the time goes", fontsize=10)
    ax.tick_params(axis="x", rotation=20)
    handles, labels = ax.get_legend_handles_labels()
    ax.legend(
        handles[::-1], labels[::-1], fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False
    )  # beside, top part on top
    return _save(fig, path)


def _failures(report: dict[str, Any], key: str) -> Counter[str]:
    total: Counter[str] = Counter()
    for a in report["ablations"]:
        total.update(report["totals"][a].get(key, {}))
    return total


def _counts(counts: Counter[str], title: str, unit: str, path: Path) -> Path:
    plt = _pyplot()
    items = counts.most_common(12)
    fig, ax = plt.subplots(figsize=(6.0, 1.0 + 0.35 * max(1, len(items))))
    if items:
        labels = [k if len(k) <= 40 else k[:39] + "…" for k, _ in items][::-1]
        bars = ax.barh(labels, [v for _, v in items][::-1], color="#d65f5f")
        ax.bar_label(bars, padding=2, fontsize=8)
        ax.set_xlabel(unit)
    else:
        ax.text(0.5, 0.5, "no failures", ha="center", va="center", transform=ax.transAxes)
        ax.set_axis_off()
    ax.set_title(title, fontsize=10)
    return _save(fig, path)
