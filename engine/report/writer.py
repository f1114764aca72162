"""``esk report``: write report.json, report.md, plots and episode pages; print the table."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from engine.app.config import ReportSpec
from engine.errors import ConfigError
from engine.report.report import build_report, to_html, to_markdown


def write_report(spec: ReportSpec, console: Console) -> dict[str, Any]:
    """Aggregate ``spec.dir`` (one dir, or several side by side) and write everything into ``spec.out``."""
    roots = [Path(d) for d in spec.dirs()]
    if not roots:
        raise ConfigError("report.dir", "no run or sweep directory given", hint="usage: esk report DIR [DIR…]")
    for root in roots:
        if not root.is_dir():
            raise ConfigError(
                "report.dir",
                f"'{root}' is not a directory",
                value=str(root),
                hint="give the run or sweep dir of `esk run` (it holds summary.json files)",
            )
    report = build_report(roots)
    out = Path(spec.out) if spec.out else default_out(roots)
    out.mkdir(parents=True, exist_ok=True)
    report["pages"] = write_pages(roots, out / "episodes", spec.pages, report)
    pages = len(report["pages"])
    (out / "report.json").write_text(json.dumps(report, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    (out / "report.md").write_text(to_markdown(report), encoding="utf-8")
    (out / "report.html").write_text(to_html(report), encoding="utf-8")
    if spec.plots:
        from engine.report.plots import write_plots

        write_plots(report, out / "plots")
    console.print(table(report))
    for line in failing_lines(report):
        console.print(line, markup=False, highlight=False)
    console.print(
        f"wrote {out / 'report.md'}, {out / 'report.html'}, {out / 'report.json'}"
        + (f", plots in {out / 'plots'}" if spec.plots else "")
        + (f", {pages} episode pages in {out / 'episodes'}" if pages else ""),
        markup=False,
        highlight=False,
    )
    return report


def default_out(roots: list[Path]) -> Path:
    """DIR/report for one dir; for several, ``report`` in the dir that holds them all (``multirun/report`` for
    ``multirun/a multirun/b``)."""
    if len(roots) == 1:
        return roots[0] / "report"
    return Path(os.path.commonpath([r.resolve() for r in roots])) / "report"


def page_name(root: Path, trace: Path, prefix: str = "") -> str:
    """The episode page's file name for a trace under ``root`` (``prefix``: the dir's label, with several dirs)."""
    name = "_".join(trace.relative_to(root).with_suffix("").parts).replace("=", "-").replace(",", "_") + ".html"
    return f"{prefix}_{name}" if prefix else name


def write_pages(roots: Path | list[Path], out: Path, limit: int, report: dict[str, Any]) -> dict[str, str]:
    """Viewer pages for up to ``limit`` episodes, failing ones first, and ``index.html`` listing them by
    task, seed, outcome and reason (failures first). Returns trace path → page name."""
    from engine.report.graph import find_traces
    from engine.report.index import write_index
    from engine.report.report import root_labels
    from engine.report.viewer import write_page

    if not limit:
        return {}
    roots = [roots] if isinstance(roots, Path) else roots
    labels = root_labels(roots) if len(roots) > 1 else [""]
    failing = [Path(f["trace"]) for t in report["tasks"] for c in report["cells"][t].values() for f in c["failing"] if f["trace"]]
    found = [p for root in roots for p in find_traces(root)]
    traces = list(dict.fromkeys([p for p in failing if p.is_file()] + found))[:limit]
    pages: dict[str, str] = {}
    for path in traces:
        index = next((i for i, r in enumerate(roots) if path.is_relative_to(r)), None)
        if index is None:
            continue  # a failing row's trace outside the dirs given (a moved run dir)
        name = page_name(roots[index], path, labels[index])
        write_page(path, out / name)
        pages[str(path)] = name
    if pages:
        write_index(roots, out / "index.html", pages)
    return pages


def failing_lines(report: dict[str, Any], limit: int = 20) -> list[str]:
    """Console lines naming the failing seeds: task, ablation, seed, subgoal, code, why."""
    lines = []
    for t in report["tasks"]:
        for a, cell in report["cells"][t].items():
            for f in cell["failing"]:
                where = f"on '{f['subgoal']}'" if f.get("subgoal") else ""
                lines.append(f"failed: {t} [{a}] seed {f['seed']} ({f['reason']}) {where}: {f['code'] or '?'} — {f['words']}")
    if len(lines) > limit:
        lines = [*lines[:limit], f"… and {len(lines) - limit} more failing episodes (report.md lists them all)"]
    return lines


def table(report: dict[str, Any]) -> Table:
    """Task × ablation success (%), with the macro average row."""
    t = Table(title=f"success (%) — {report['root']}")
    t.add_column("task")
    for a in report["ablations"]:
        t.add_column(a, justify="right")
    for task in report["tasks"]:
        cells = report["cells"][task]
        t.add_row(
            task, *(f"{100 * cells[a]['success_rate']:.0f} ({cells[a]['episodes']})" if a in cells else "–" for a in report["ablations"])
        )
    t.add_row("[bold]macro avg.[/]", *(f"[bold]{100 * report['macro'][a]:.1f}[/]" for a in report["ablations"]), end_section=True)
    return t
