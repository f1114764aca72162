"""PNG plots of a report (matplotlib, Agg backend): success by ablation, per task, and time breakdown."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from engine.report.report import TIME_PARTS


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    _pyplot().close(fig)
    return path


def write_plots(report: dict[str, Any], out_dir: Path) -> list[Path]:
    """Write the three plots into ``out_dir``; return their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    return [_by_ablation(report, out_dir / "success_by_ablation.png"), _by_task(report, out_dir / "success_by_task.png"), _time(report, out_dir / "time_breakdown.png")]


def _by_ablation(report: dict[str, Any], path: Path) -> Path:
    plt = _pyplot()
    abl = report["ablations"]
    fig, ax = plt.subplots(figsize=(1.6 + 1.2 * len(abl), 3.2))
    values = [100 * report["macro"][a] for a in abl]
    bars = ax.bar(abl, values, color=["#3b7d4f", "#c9842b", "#4a78b5", "#9a5ba8"][: len(abl)] + ["#888888"] * max(0, len(abl) - 4))
    ax.bar_label(bars, fmt="%.1f")
    ax.set_ylim(0, 105)
    ax.set_ylabel("macro success (%)")
    ax.set_title(f"Success by ablation ({len(report['tasks'])} tasks)")
    return _save(fig, path)


def _by_task(report: dict[str, Any], path: Path) -> Path:
    plt = _pyplot()
    tasks, abl = report["tasks"], report["ablations"]
    width = 0.8 / max(1, len(abl))
    fig, ax = plt.subplots(figsize=(max(5.0, 0.9 * len(tasks) * max(1, len(abl)) * 0.6), 3.6))
    for i, a in enumerate(abl):
        xs = [j + i * width for j in range(len(tasks))]
        ys = [100 * report["cells"][t][a]["success_rate"] if a in report["cells"][t] else 0 for t in tasks]
        ax.bar(xs, ys, width, label=a)
    ax.set_xticks([j + width * (len(abl) - 1) / 2 for j in range(len(tasks))], tasks, rotation=30, ha="right")
    ax.set_ylim(0, 105)
    ax.set_ylabel("success (%)")
    ax.legend(fontsize=8, ncols=min(4, len(abl)))
    ax.set_title("Success by task")
    return _save(fig, path)


def _time(report: dict[str, Any], path: Path) -> Path:
    plt = _pyplot()
    abl = report["ablations"]
    fig, ax = plt.subplots(figsize=(1.6 + 1.2 * len(abl), 3.2))
    bottom = [0.0] * len(abl)
    for part in TIME_PARTS:
        per_episode = [report["totals"][a]["time_s"][part] / max(1, report["totals"][a]["episodes"]) for a in abl]
        ax.bar(abl, per_episode, bottom=bottom, label=part)
        bottom = [b + v for b, v in zip(bottom, per_episode, strict=True)]
    ax.set_ylabel("seconds per episode")
    ax.set_title("Where the time goes")
    ax.legend(fontsize=8)
    return _save(fig, path)
