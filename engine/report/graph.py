"""Export the compiled phase machine as mermaid, DOT, SVG, PNG or JSON, optionally with trace counts.

The drawing is generated from the same edge list the ``transitions`` machine is built from, so what is
drawn is what runs. An overlay (from a run or sweep dir's traces) labels every transition with how often it
was taken and every phase with how many of its decisions were blocked.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from engine.compile.compiled import CompiledLoop
from engine.errors import EskError
from engine.record.trace import read_trace
from engine.runtime.events import ChunkExecuted, DecisionBlocked, DecisionMade, PhaseChanged
from engine.spec.loop import TERMINALS


@dataclass
class Overlay:
    """Visit and block counts aggregated from traces."""

    transitions: Counter[tuple[str, str, str]] = field(default_factory=Counter)  # (source, trigger, dest)
    subgoal_chunks: Counter[str] = field(default_factory=Counter)  # by subgoal text
    decisions: Counter[str] = field(default_factory=Counter)  # by phase
    blocked: Counter[str] = field(default_factory=Counter)  # by phase
    episodes: int = 0

    def block_rate(self, phase: str) -> float:
        """Blocked decisions / decisions in ``phase``."""
        return self.blocked[phase] / self.decisions[phase] if self.decisions[phase] else 0.0


def overlay_from_traces(paths: Iterable[Path]) -> Overlay:
    """Fold trace files into an overlay."""
    ov = Overlay()
    for path in paths:
        trace = read_trace(path)
        ov.episodes += 1
        for ev in trace.events:
            if isinstance(ev, PhaseChanged):
                ov.transitions[(ev.source, ev.trigger, ev.dest)] += 1
            elif isinstance(ev, DecisionMade):
                ov.decisions[ev.phase] += 1
            elif isinstance(ev, DecisionBlocked):
                ov.blocked[ev.phase] += 1
            elif isinstance(ev, ChunkExecuted) and ev.subgoal:
                ov.subgoal_chunks[ev.subgoal] += 1
    return ov


def find_traces(root: str | Path) -> list[Path]:
    """Every episode trace under a run or sweep dir."""
    root = Path(root)
    if not root.exists():
        raise EskError(f"{root}: no such run or sweep dir")
    return sorted(root.rglob("episode_*.jsonl"))


@dataclass(frozen=True)
class TaskPlan:
    """A task's plan template, drawn beside the phase machine (``esk graph graph.plan=true``)."""

    task: str
    subgoals: tuple[str, ...]


def task_plan(task: dict[str, Any]) -> TaskPlan:
    """The plan of a task config (its ``plan:`` list)."""
    return TaskPlan(str(task.get("name", "task")), tuple(str(s) for s in task.get("plan") or ()))


def plan_phases(c: CompiledLoop) -> list[str]:
    """Phases a subgoal passes through: those with a skill reading the loop's subgoal artifact, in order."""
    kind = c.roles.subgoal
    if kind is None:
        return []
    return [
        p
        for p in c.order
        if p != c.roles.recovery_phase
        and any(kind in {k for k, _ in c.skills[s].reads} | set(c.skills[s].optional) for s in c.phases[p].skills)
    ]


def _through(c: CompiledLoop) -> str:
    phases = " → ".join(plan_phases(c)) or "the loop"
    return phases + (f" ({c.roles.recovery_phase} on failure)" if c.roles.recovery_phase else "")


def _subgoal_label(i: int, text: str, ov: Overlay | None) -> str:
    return f"{i + 1}. {text}" + (f" (×{ov.subgoal_chunks[text]} chunks)" if ov is not None else "")


def _edge_label(trigger: str) -> str:
    """AdvanceStage / FinishRun decisions, or the route's name."""
    return {"advance": "AdvanceStage", "finish": "FinishRun"}.get(trigger, trigger.removeprefix("route_"))


def _drawn(c: CompiledLoop, ov: Overlay | None) -> list[Any]:
    """Edges worth drawing: FinishRun edges are folded into a note when every phase accepts FinishRun
    (unless an overlay shows one was taken)."""
    everywhere = all(p.finish_allowed for p in c.phases.values())
    keep = [e for e in c.edges if not (everywhere and e.trigger == "finish" and not (ov and ov.transitions[(e.source, e.trigger, e.dest)]))]
    return sorted(keep, key=lambda e: (c.states.index(e.source), e.trigger, e.dest))


def _finish_note(c: CompiledLoop) -> str:
    return "FinishRun is accepted in every phase (G_finish)" if all(p.finish_allowed for p in c.phases.values()) else ""


def to_mermaid(c: CompiledLoop, ov: Overlay | None = None, plan: TaskPlan | None = None) -> str:
    """``stateDiagram-v2`` text (with the task's plan as a composite state beside the machine)."""
    lines = ["stateDiagram-v2", f"    [*] --> {c.start}"]
    if plan is not None and plan.subgoals:
        lines.append(f'    state "plan of {_mermaid_text(plan.task)}" as task_plan {{')
        for i, text in enumerate(plan.subgoals):
            lines.append(f"        subgoal_{i}: {_mermaid_text(_subgoal_label(i, text, ov))}")
            if i:
                lines.append(f"        subgoal_{i - 1} --> subgoal_{i}")
        lines.append("    }")
        lines.append(f"    note right of task_plan: each subgoal passes {_through(c)}")
    for e in _drawn(c, ov):
        label = _edge_label(e.trigger)
        if ov is not None:
            label += f" ×{ov.transitions[(e.source, e.trigger, e.dest)]}"
        lines.append(f"    {e.source} --> {e.dest}: {label}")
    for t in TERMINALS:
        if t in c.states:
            lines.append(f"    {t} --> [*]")
    if ov is not None:
        for p in c.order:
            if ov.decisions[p]:
                lines.append(f"    note right of {p}: {ov.decisions[p]} decisions, {ov.blocked[p]} blocked ({ov.block_rate(p):.0%})")
    if _finish_note(c):
        lines.append(f"    note left of {c.start}: {_finish_note(c)}")
    return "\n".join(lines) + "\n"


def _mermaid_text(text: str) -> str:
    return text.replace(":", " ").replace("\n", " ").replace("{", "(").replace("}", ")")


def _dot_text(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


def _dot_plan(c: CompiledLoop, ov: Overlay | None, plan: TaskPlan) -> list[str]:
    through = plan_phases(c)
    lines = [
        "  subgraph cluster_plan {",
        f'    label="plan of {_dot_text(plan.task)}: each subgoal passes {_through(c)}";',
        '    style="rounded,dashed"; color="#888888"; fontsize=10;',
        '    node [shape=note, fillcolor="#fff8e1"];',
    ]
    for i, text in enumerate(plan.subgoals):
        lines.append(f'    "subgoal_{i}" [label="{_dot_text(_subgoal_label(i, text, ov))}"];')
        if i:
            lines.append(f'    "subgoal_{i - 1}" -> "subgoal_{i}" [style=solid, color="#888888"];')
    lines.append("  }")
    if through and plan.subgoals:
        lines.append(f'  "subgoal_0" -> "{through[0]}" [style=dotted, color="#888888", label="runs through", fontsize=9];')
    return lines


def to_dot(c: CompiledLoop, ov: Overlay | None = None, plan: TaskPlan | None = None) -> str:
    """Graphviz DOT text (with the task's plan as a cluster beside the machine)."""
    title = _finish_note(c) + (f"; overlay of {ov.episodes} episodes" if ov is not None else "")
    lines = [
        "digraph loop {",
        "  rankdir=LR;",
        f'  label="{title}"; labelloc=b; fontname="Helvetica"; fontsize=11;',
        '  node [shape=box, style="rounded,filled", fillcolor="#eef3fb", fontname="Helvetica"];',
        '  edge [fontname="Helvetica", fontsize=10];',
    ]
    lines.append("  start [shape=point, width=0.15, fillcolor=black];")
    lines.append(f'  start -> "{c.start}";')
    for s in c.states:
        if s in TERMINALS:
            lines.append(
                f'  "{s}" [shape=doublecircle, label="{s}", fontsize=10, fillcolor="{"#dff5e1" if s == "FINISH" else "#fbe3e3"}"];'
            )
            continue
        skills = ", ".join(c.phases[s].skills)
        extra = ""
        if ov is not None and ov.decisions[s]:
            rate = ov.block_rate(s)
            extra = f"\\n{ov.decisions[s]} decisions, {rate:.0%} blocked"
            lines.append(f'  "{s}" [label="{s}\\n[{skills}]{extra}", fillcolor="{_heat(rate)}"];')
        else:
            lines.append(f'  "{s}" [label="{s}\\n[{skills}]"];')
    for e in _drawn(c, ov):
        attrs = [f'label="{_edge_label(e.trigger)}"', "style=dashed" if e.trigger.startswith("route_") else "style=solid"]
        if ov is not None:
            n = ov.transitions[(e.source, e.trigger, e.dest)]
            attrs[0] = f'label="{_edge_label(e.trigger)} ×{n}"'
            attrs.append(f"penwidth={1 + math.log1p(n):.2f}")
            if n == 0:
                attrs.append('color="#bbbbbb", fontcolor="#999999"')
        lines.append(f'  "{e.source}" -> "{e.dest}" [{", ".join(attrs)}];')
    if plan is not None and plan.subgoals:
        lines += _dot_plan(c, ov, plan)
    lines.append("}")
    return "\n".join(lines) + "\n"


def _heat(rate: float) -> str:
    """White to red by block rate."""
    g = int(243 - 140 * min(1.0, rate * 2))
    return f"#fb{g:02x}{g:02x}"


def to_json(c: CompiledLoop, ov: Overlay | None = None, plan: TaskPlan | None = None) -> str:
    """The sorted snapshot, plus the overlay counts and the task's plan when given."""
    snap = c.snapshot()
    if plan is not None:
        snap["plan"] = {"task": plan.task, "subgoals": list(plan.subgoals), "phases": plan_phases(c)}
    if ov is not None:
        snap["overlay"] = {
            "episodes": ov.episodes,
            "transitions": {f"{s}>{t}>{d}": n for (s, t, d), n in sorted(ov.transitions.items())},
            "decisions": dict(sorted(ov.decisions.items())),
            "blocked": dict(sorted(ov.blocked.items())),
            "subgoal_chunks": dict(sorted(ov.subgoal_chunks.items())),
        }
    return json.dumps(snap, indent=2, sort_keys=True) + "\n"


def render(dot: str, path: Path, fmt: str) -> None:
    """Render DOT to SVG or PNG with Graphviz (the pygraphviz wheel bundles it; a system ``dot`` also works)."""
    try:
        import pygraphviz
    except ImportError:
        pygraphviz = None
    if pygraphviz is not None:
        pygraphviz.AGraph(string=dot).draw(str(path), format=fmt, prog="dot")
        return
    import shutil
    import subprocess

    exe = shutil.which("dot")
    if exe is None:
        raise EskError("rendering svg/png needs Graphviz: pip install pygraphviz (or install the 'dot' program)")
    subprocess.run([exe, f"-T{fmt}", "-o", str(path)], input=dot.encode(), check=True)
