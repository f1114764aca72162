"""``esk report``: write report.json, report.md, plots and episode pages; print the table."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table

from engine.app.config import ReportSpec
from engine.errors import ConfigError
from engine.report.report import build_report, to_markdown


def write_report(spec: ReportSpec, console: Console) -> dict[str, Any]:
    """Aggregate ``spec.dir`` and write everything into ``spec.out`` (default DIR/report)."""
    if spec.dir is None:
        raise ConfigError("report.dir", "no run or sweep directory given", hint="usage: esk report DIR")
    if not Path(spec.dir).is_dir():
        raise ConfigError("report.dir", f"'{spec.dir}' is not a directory", value=spec.dir, hint="give the run or sweep dir of `esk run` (it holds summary.json files)")
    report = build_report(spec.dir)
    out = Path(spec.out or Path(spec.dir) / "report")
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.json").write_text(json.dumps(report, indent=2, sort_keys=True) + "\n", encoding="utf-8")
    (out / "report.md").write_text(to_markdown(report), encoding="utf-8")
    if spec.plots:
        from engine.report.plots import write_plots

        write_plots(report, out / "plots")
    pages = _pages(Path(spec.dir), out / "episodes", spec.pages)
    console.print(table(report))
    console.print(f"wrote {out / 'report.md'}, {out / 'report.json'}" + (f", plots in {out / 'plots'}" if spec.plots else "") + (f", {pages} episode pages in {out / 'episodes'}" if pages else ""))
    return report


def _pages(root: Path, out: Path, limit: int) -> int:
    from engine.report.graph import find_traces
    from engine.report.viewer import write_page

    traces = find_traces(root)[:limit] if limit else []
    links = []
    for path in traces:
        name = "_".join(path.relative_to(root).with_suffix("").parts).replace("=", "-").replace(",", "_") + ".html"
        write_page(path, out / name)
        links.append(f'<li><a href="{name}">{path.relative_to(root)}</a></li>')
    if links:
        (out / "index.html").write_text("<!doctype html><meta charset='utf-8'><title>episodes</title><ul>" + "".join(links) + "</ul>\n", encoding="utf-8")
    return len(links)


def table(report: dict[str, Any]) -> Table:
    """Task × ablation success (%), with the macro average row."""
    t = Table(title=f"success (%) — {report['root']}")
    t.add_column("task")
    for a in report["ablations"]:
        t.add_column(a, justify="right")
    for task in report["tasks"]:
        cells = report["cells"][task]
        t.add_row(task, *(f"{100 * cells[a]['success_rate']:.0f} ({cells[a]['episodes']})" if a in cells else "–" for a in report["ablations"]))
    t.add_row("[bold]macro avg.[/]", *(f"[bold]{100 * report['macro'][a]:.1f}[/]" for a in report["ablations"]), end_section=True)
    return t
