"""``episodes/index.html``: every episode with a viewer page, by task, seed, outcome and reason, failures
first. Every string from a run (task names, reasons, subgoals) is HTML-escaped."""

from __future__ import annotations

import html
from collections.abc import Sequence
from pathlib import Path

from engine.record.trace import read_trace
from engine.report.explain import FailureExplainer

_STYLE = (
    "body{font:14px/1.4 system-ui,sans-serif;margin:1.5em}table{border-collapse:collapse}td,th{border-bottom:1px solid #ddd;"
    "padding:3px 10px;text-align:left}tr.failure td{background:#ffebee}tr.success td{background:#f1f8e9}"
)


def _row(roots: list[Path], trace_path: str, page: str) -> dict[str, object]:
    trace = read_trace(trace_path)
    end = trace.end
    explainer = FailureExplainer()
    for ev in [trace.header, *trace.events]:
        explainer.on_event(ev)
    success = bool(end and end.success)
    reason = end.reason if end is not None else "did not finish (crash or kill)"
    failure = explainer.explain(success, reason) or {}
    root = next((r for r in roots if Path(trace_path).is_relative_to(r)), None)
    shown = str(Path(trace_path).relative_to(root)) if root is not None else trace_path
    return {
        "task": trace.header.task,
        "seed": trace.header.seed,
        "success": success,
        "reason": reason,
        "subgoal": failure.get("subgoal") or "",
        "code": failure.get("code") or "",
        "words": failure.get("words") or "",
        "page": page,
        "trace": shown if root is None or len(roots) == 1 else str(Path(root.name) / shown),
    }


def write_index(root: Path | Sequence[Path], out: Path, pages: dict[str, str]) -> Path:
    """Write the index of ``pages`` (trace path → page file name) of one run or sweep dir, or several."""
    roots = [root] if isinstance(root, Path) else list(root)
    rows = [_row(roots, trace, page) for trace, page in pages.items()]
    rows.sort(key=lambda r: (r["success"], str(r["task"]), int(r["seed"])))  # failures first
    failed = sum(not r["success"] for r in rows)
    e = html.escape
    body = [
        f"<!doctype html><html lang='en'><head><meta charset='utf-8'><title>episodes — {e(', '.join(r.name for r in roots))}</title><style>{_STYLE}</style></head><body>",
        f"<h1>Episodes of {e(', '.join(str(r) for r in roots))}</h1><p>{len(rows)} episodes, {failed} failed (listed first).</p>",
        "<table id='episodes'><thead><tr><th>task</th><th>seed</th><th>outcome</th><th>reason</th><th>failing subgoal</th><th>failure</th><th>why</th><th>page</th></tr></thead><tbody>",
    ]
    for r in rows:
        outcome = "success" if r["success"] else "failure"
        body.append(
            f"<tr class='{outcome}'><td>{e(str(r['task']))}</td><td>{int(r['seed'])}</td><td>{outcome}</td><td>{e(str(r['reason']))}</td>"
            f"<td>{e(str(r['subgoal']))}</td><td>{e(str(r['code']))}</td><td>{e(str(r['words']))}</td>"
            f"<td><a href='{e(str(r['page']), quote=True)}'>{e(str(r['trace']))}</a></td></tr>"
        )
    body.append("</tbody></table></body></html>\n")
    out.write_text("\n".join(body), encoding="utf-8")
    return out
