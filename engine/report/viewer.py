"""A self-contained HTML page per episode: camera frames, phase timeline, decisions, blocks, verdicts.

Everything (data, images as PNG data URIs, CSS, script) is inside the one file, so a page can be mailed,
archived or opened from a sweep dir without a server.
"""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from engine.record.trace import Trace, read_trace
from engine.runtime.events import ArtifactWritten, ChunkExecuted, DecisionBlocked, DecisionMade, FailureRecorded, PhaseChanged, SkillRan

MAX_FRAMES = 80


def _png(image: np.ndarray) -> str:
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(buf, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


def _frames(trace: Trace) -> list[dict[str, Any]]:
    frames = []
    for ev in trace.of_type(ArtifactWritten):
        if ev.kind != "observation" or ev.value is None:
            continue
        value = trace.value(ev)
        data = value.get("data", {}) if isinstance(value, dict) else {}
        for name, arr in data.items():
            if isinstance(arr, np.ndarray) and arr.dtype == np.uint8 and arr.ndim == 3:
                frames.append({"step": ev.step, "env_step": value.get("step"), "camera": name, "src": _png(arr)})
    if len(frames) > MAX_FRAMES:
        keep = np.linspace(0, len(frames) - 1, MAX_FRAMES).round().astype(int)
        frames = [frames[i] for i in sorted(set(keep.tolist()))]
    return frames


def _timeline(trace: Trace, last_step: int) -> list[dict[str, Any]]:
    segments, phase, start = [], "observe", 0
    first = trace.events[0] if trace.events else None
    if isinstance(first, DecisionMade):
        phase = first.phase
    for ev in trace.of_type(PhaseChanged):
        segments.append({"phase": phase, "start": start, "end": ev.step})
        phase, start = ev.dest, ev.step + 1
    segments.append({"phase": phase, "start": start, "end": max(start, last_step)})
    return [s for s in segments if s["end"] >= s["start"]]


def _rows(trace: Trace) -> list[dict[str, Any]]:
    rows: dict[int, dict[str, Any]] = {}
    for ev in trace.events:
        if isinstance(ev, DecisionMade):
            d = ev.decision
            rows[ev.step] = {
                "step": ev.step,
                "phase": ev.phase,
                "decision": f"run {d['skill']}" if d.get("kind") == "run_skill" else d.get("kind"),
                "outcome": "ok",
                "notes": [],
            }
        row = rows.get(ev.step)
        if row is None:
            continue
        if isinstance(ev, DecisionBlocked):
            row["outcome"] = "blocked"
            row["notes"].append(f"blocked {ev.code}: {ev.detail}")
        elif isinstance(ev, SkillRan) and ev.status != "ok":
            row["outcome"] = "failed"
        elif isinstance(ev, FailureRecorded):
            row["notes"].append(f"{'infra ' if ev.infra else ''}failure {ev.code}")
        elif isinstance(ev, ChunkExecuted):
            row["notes"].append(f"chunk H={ev.horizon} → env step {ev.env_steps}")
        elif isinstance(ev, ArtifactWritten) and ev.kind in ("verification", "recovery") and isinstance(ev.summary, dict):
            s = ev.summary
            row["notes"].append(
                f"verdict {s.get('route')}" if ev.kind == "verification" else f"recovery {s.get('strategy')} ({s.get('code')})"
            )
        elif isinstance(ev, PhaseChanged):
            row["notes"].append(f"→ {ev.dest}" + (f" via {ev.route}" if ev.route else ""))
    return [dict(r, notes="; ".join(r["notes"])) for r in rows.values()]


def page_data(trace: Trace) -> dict[str, Any]:
    """Everything the page shows, as JSON."""
    end = trace.end
    rows = _rows(trace)
    last = rows[-1]["step"] if rows else 0
    verdicts = [
        {"step": e.step, **e.summary} for e in trace.of_type(ArtifactWritten) if e.kind == "verification" and isinstance(e.summary, dict)
    ]
    recoveries = [
        {"step": e.step, **e.summary} for e in trace.of_type(ArtifactWritten) if e.kind == "recovery" and isinstance(e.summary, dict)
    ]
    from engine.report.explain import FailureExplainer, one_line

    explainer = FailureExplainer()
    for ev in [trace.header, *trace.events]:
        explainer.on_event(ev)
    failure = explainer.explain(bool(end and end.success), "did not finish" if end is None else end.reason)
    return {
        "failure": one_line(failure) if failure else "",
        "task": trace.header.task,
        "seed": trace.header.seed,
        "instruction": trace.header.instruction,
        "success": None if end is None else end.success,
        "reason": "did not finish (crash or kill)" if end is None else end.reason,
        "env_steps": None if end is None else end.env_steps,
        "timeline": _timeline(trace, last),
        "rows": rows,
        "verdicts": verdicts,
        "recoveries": recoveries,
        "frames": _frames(trace),
    }


def write_page(trace_path: str | Path, out: str | Path) -> Path:
    """Render one trace into a self-contained HTML file."""
    data = page_data(read_trace(trace_path))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    payload = json.dumps(data).replace("</", "<\\/")
    out.write_text(
        _TEMPLATE.replace("__TITLE__", html.escape(f"{data['task']} seed {data['seed']}")).replace("__DATA__", payload), encoding="utf-8"
    )
    return out


_TEMPLATE = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>__TITLE__</title>
<style>
body{font:14px/1.4 system-ui,sans-serif;margin:1.5em;color:#222}h1{font-size:1.3em}h2{font-size:1.05em;margin-top:1.4em}
#outcome.ok{color:#2e7d32}#outcome.bad{color:#c62828}#timeline{display:flex;height:28px;border:1px solid #ccc;margin:.5em 0}
.seg{height:100%;font-size:11px;color:#fff;overflow:hidden;white-space:nowrap;text-align:center;line-height:28px}
.observe{background:#5c6bc0}.plan{background:#8e24aa}.preflight{background:#00897b}.execute{background:#f4511e}
.verify{background:#3949ab}.recover{background:#c62828}.FINISH,.ABORT{background:#555}
#frames{display:flex;flex-wrap:wrap;gap:6px}figure{margin:0;text-align:center;font-size:11px}figure img{width:120px;image-rendering:pixelated}
table{border-collapse:collapse;font-size:12px}td,th{border-bottom:1px solid #eee;padding:2px 8px;text-align:left}
tr.blocked td{background:#fff3e0}tr.failed td{background:#ffebee}
</style></head><body>
<h1 id="title"></h1><p id="instruction"></p><p id="outcome"></p><p id="why"></p>
<h2>Phase timeline (loop steps)</h2><div id="timeline"></div>
<h2>Camera frames</h2><div id="frames"></div>
<h2>Verdicts and recoveries</h2><ul id="verdicts"></ul>
<h2>Decisions</h2><table id="decisions"><thead><tr><th>step</th><th>phase</th><th>decision</th><th>outcome</th><th>what happened</th></tr></thead><tbody></tbody></table>
<script type="application/json" id="data">__DATA__</script>
<script>
const d = JSON.parse(document.getElementById('data').textContent);
const el = (tag, attrs, text) => { const e = document.createElement(tag); Object.assign(e, attrs || {}); if (text !== undefined) e.textContent = text; return e; };
document.getElementById('title').textContent = `${d.task} — seed ${d.seed}`;
document.getElementById('instruction').textContent = d.instruction;
const out = document.getElementById('outcome');
out.textContent = `${d.success ? 'success' : 'failure'} (${d.reason})` + (d.env_steps !== null ? `, ${d.env_steps} env steps` : '');
out.className = d.success ? 'ok' : 'bad';
if (d.failure) document.getElementById('why').textContent = 'failed ' + d.failure;
const total = Math.max(1, d.timeline.reduce((n, s) => n + s.end - s.start + 1, 0));
for (const s of d.timeline) {
  const seg = el('div', {className: 'seg ' + s.phase, title: `${s.phase}: steps ${s.start}-${s.end}`}, s.phase);
  seg.style.width = (100 * (s.end - s.start + 1) / total) + '%';
  document.getElementById('timeline').appendChild(seg);
}
const frames = document.getElementById('frames');
if (!d.frames.length) frames.appendChild(el('p', {}, 'No camera frames in this trace (run with env.vision=true to record them).'));
for (const f of d.frames) {
  const fig = el('figure', {className: 'frame'});
  fig.appendChild(el('img', {src: f.src, alt: `${f.camera} at env step ${f.env_step}`}));
  fig.appendChild(el('figcaption', {}, `${f.camera} @ ${f.env_step}`));
  frames.appendChild(fig);
}
const vs = document.getElementById('verdicts');
for (const v of d.verdicts) vs.appendChild(el('li', {className: 'verdict'}, `step ${v.step}: ${v.subgoal}. ${v.text} (chunk ${v.chunks}) → ${v.route}` + (v.failure ? ` (${v.failure})` : '')));
for (const r of d.recoveries) vs.appendChild(el('li', {className: 'recovery'}, `step ${r.step}: recovery ${r.strategy} for ${r.code}` + (r.insert && r.insert.length ? `, inserting ${r.insert.join(', ')}` : '')));
const body = document.querySelector('#decisions tbody');
for (const r of d.rows) {
  const tr = el('tr', {className: 'row ' + r.outcome});
  for (const v of [r.step, r.phase, r.decision, r.outcome, r.notes]) tr.appendChild(el('td', {}, String(v)));
  body.appendChild(tr);
}
</script></body></html>
"""
