"""Samples for the verifier, the scheduler and the planner, rebuilt from traces (paper §4.2).

Each component gets only its own interface's fields, exactly as it received them at that step:

- **verifier**: the observation the ``verify_progress`` skill read (the one captured after the chunk), the active
  subgoal, its index, the plan, chunks spent → the verdict that was given (route, done, failure code);
- **scheduler**: Ψ rebuilt by :func:`engine.runtime.context.replay` (the same builder the loop runs, fed the same
  events), the admissible set, the decision taken, and — for a decision a guard refused — its block code
  (a negative);
- **planner**: the instruction and the observation ``build_plan`` read → the plan it returned, with a chunk budget
  per subgoal estimated from demonstrations (:func:`chunk_budgets`).

A trace is read with :func:`engine.read_trace`; the run's ``config.yaml`` gives the compiled loop Ψ is rebuilt with.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from engine import ConfigError, EskError, read_trace, validate_config
from engine.runtime.context import replay
from engine.runtime.events import ArtifactWritten, ChunkExecuted, DecisionBlocked

#: The verifier's verdict classes: a subgoal is done, needs another chunk, or failed with a code.
DONE, CONTINUE = "done", "continue"


@dataclass
class VerifierSample:
    """One verifier call: its inputs (the VerifyRequest fields but ``world``) and the verdict given."""

    episode: str
    step: int
    instruction: str
    subgoal: str
    subgoal_index: int
    chunks_on_subgoal: int
    plan: list[str]
    observation: dict[str, np.ndarray]
    route: str
    done: bool
    failure: str | None

    @property
    def label(self) -> str:
        """``done``, ``continue`` or the failure code (the route follows from it and the plan)."""
        return DONE if self.done else (self.failure or CONTINUE) if self.route != "continue" else CONTINUE


@dataclass
class SchedulerSample:
    """One scheduler proposal: Ψ as the scheduler saw it, the admissible set, the decision, its block code if refused."""

    episode: str
    step: int
    context: dict[str, Any]
    admissible: list[str]
    decision: dict[str, Any]
    label: str
    blocked: str | None = None
    scheduler: str = ""


@dataclass
class PlannerSample:
    """One planner call: instruction and the observation it read → the plan, with chunk budgets per subgoal."""

    episode: str
    task: str
    instruction: str
    template: list[str]
    observation: dict[str, np.ndarray]
    plan: list[str]
    budgets: list[int] = field(default_factory=list)


def decision_label(decision: Mapping[str, Any]) -> str:
    """``run:<skill>``, ``advance``, ``finish`` or ``invalid`` (the labels of the admissible set)."""
    kind = decision.get("kind")
    if kind == "run_skill":
        return f"run:{decision.get('skill')}"
    return str(kind) if kind in ("advance", "finish") else "invalid"


def run_traces(runs: Iterable[str | Path]) -> list[tuple[Path, Path]]:
    """(run dir, trace) for every ``traces/episode_*.jsonl`` under the run (or sweep) dirs, in a stable order."""
    out: list[tuple[Path, Path]] = []
    for run in runs:
        root = Path(run)
        if not root.is_dir():
            raise ConfigError("runs", f"no such run dir: {run}", hint="pass run dirs written by `esk run` or `esk collect`")
        found = sorted(root.rglob("traces/episode_*.jsonl"))
        if not found:
            raise ConfigError(str(root), "traces: none found", hint="run `esk run` (run.trace.enabled=true) first")
        out.extend((p.parent.parent, p) for p in found)
    return out


def run_config(run_dir: Path) -> dict[str, Any]:
    """The resolved config a run dir was written with (``config.yaml``)."""
    from omegaconf import OmegaConf

    path = run_dir / "config.yaml"
    if not path.is_file():
        raise ConfigError(str(path), "config.yaml: missing (Ψ is rebuilt with the run's own loop)", hint="pass a run dir written by esk")
    data = OmegaConf.to_container(OmegaConf.load(path), resolve=True)
    assert isinstance(data, dict)
    return data


def _trace(path: Path) -> Any:
    try:
        return read_trace(path)
    except (EskError, OSError, ValueError) as e:
        raise ConfigError(
            str(path), f"trace: unreadable ({str(e).splitlines()[0][:120]})", hint="delete it or rerun that episode"
        ) from None


def _obs_data(value: Any) -> dict[str, np.ndarray]:
    data = value.get("data", {}) if isinstance(value, dict) else {}
    return {k: np.asarray(v) for k, v in data.items()}


def _needs_values(path: Path, ev: ArtifactWritten) -> None:
    if ev.value is None:
        raise ConfigError(str(path), "artifact values: the trace stores summaries only", hint="collect with run.trace.values=true")


def verifier_samples(path: Path) -> list[VerifierSample]:
    """Every verifier call of one trace (the observation, subgoal and plan current when ``verify_progress`` ran)."""
    tr = _trace(path)
    obs: dict[str, np.ndarray] = {}
    subgoal: dict[str, Any] = {}
    plan: list[str] = []
    out = []
    for ev in tr.events:
        if not isinstance(ev, ArtifactWritten):
            continue
        if ev.kind == "observation":
            _needs_values(path, ev)
            obs = _obs_data(tr.value(ev))
        elif ev.kind == "subgoal":
            subgoal = ev.summary or {}
        elif ev.kind == "plan":
            plan = list((ev.summary or {}).get("subgoals", []))
        elif ev.kind == "verification" and ev.producer == "verify_progress":
            v = ev.summary or {}
            out.append(
                VerifierSample(
                    episode=str(path),
                    step=ev.step,
                    instruction=tr.header.instruction,
                    subgoal=str(v.get("text") or subgoal.get("text", "")),
                    subgoal_index=int(v.get("subgoal", subgoal.get("index", 0))),
                    chunks_on_subgoal=int(v.get("chunks", 0)),
                    plan=list(plan),
                    observation=dict(obs),
                    route=str(v.get("route")),
                    done=bool(v.get("done")),
                    failure=v.get("failure"),
                )
            )
    return out


def scheduler_samples(path: Path, compiled: Any, scheduler: str = "") -> list[SchedulerSample]:
    """Every proposal of one trace with Ψ rebuilt by the loop's own context builder; refused ones carry their code."""
    tr = _trace(path)
    blocked = {
        ev.step: ev.code for ev in tr.events if isinstance(ev, DecisionBlocked) and not ev.code.startswith("chunk_")
    }  # chunk blocks are R_act's
    out = []
    for ctx, ev in replay(compiled, [tr.header, *tr.events]):
        out.append(
            SchedulerSample(
                str(path),
                ev.step,
                ctx,
                list(ev.admissible),
                dict(ev.decision),
                decision_label(ev.decision),
                blocked.get(ev.step),
                scheduler,
            )
        )
    return out


def planner_samples(path: Path, task: str = "", template: list[str] | None = None) -> list[PlannerSample]:
    """Every ``build_plan`` call of one trace: instruction and the observation it read → the plan it wrote."""
    tr = _trace(path)
    obs: dict[str, np.ndarray] = {}
    out = []
    for ev in tr.events:
        if isinstance(ev, ArtifactWritten) and ev.kind == "observation":
            _needs_values(path, ev)
            obs = _obs_data(tr.value(ev))
        elif isinstance(ev, ArtifactWritten) and ev.kind == "plan" and ev.producer == "build_plan":
            plan = list((ev.summary or {}).get("subgoals", []))
            out.append(PlannerSample(str(path), task or tr.header.task, tr.header.instruction, list(template or plan), dict(obs), plan))
    return out


def chunks_per_subgoal(path: Path) -> list[tuple[str, int]]:
    """(subgoal text, chunks executed on it until it was judged done) for one trace's completed subgoals."""
    tr = _trace(path)
    n: dict[tuple[int, str], int] = defaultdict(int)
    out = []
    current: tuple[int, str] | None = None
    for ev in tr.events:
        if isinstance(ev, ArtifactWritten) and ev.kind == "subgoal":
            s = ev.summary or {}
            current = (int(s.get("index", -1)), str(s.get("text", "")))
            n[current] = 0
        elif isinstance(ev, ChunkExecuted) and current is not None:
            n[current] += 1
        elif isinstance(ev, ArtifactWritten) and ev.kind == "verification" and current is not None and (ev.summary or {}).get("done"):
            out.append((current[1], n[current]))
    return out


def chunk_budgets(traces: Iterable[Path], successes_only: bool = True, quantile: float = 0.95, slack: int = 1) -> dict[str, int]:
    """Chunks per subgoal *verb* estimated from demonstrations: the ``quantile`` of the counts seen, plus ``slack``."""
    seen: dict[str, list[int]] = defaultdict(list)
    for path in traces:
        if successes_only:
            end = _trace(path).end
            if end is None or not end.success:
                continue
        for text, k in chunks_per_subgoal(path):
            seen[text.split()[0].lower()].append(k)
    return {verb: int(np.ceil(np.quantile(ks, quantile))) + slack for verb, ks in sorted(seen.items()) if ks}


def samples_from_runs(runs: Iterable[str | Path], components: Iterable[str] = ("verifier", "scheduler", "planner")) -> dict[str, list[Any]]:
    """All samples of the run dirs, per component (Ψ rebuilt with each run's own compiled loop)."""
    want = set(components)
    pairs = run_traces(runs)
    out: dict[str, list[Any]] = {c: [] for c in want}
    compiled_of: dict[Path, tuple[Any, str, list[str]]] = {}
    for run_dir, path in pairs:
        if run_dir not in compiled_of:
            cfg = run_config(run_dir)
            compiled_of[run_dir] = (
                validate_config(cfg).compiled,
                str((cfg.get("scheduler") or {}).get("name", "")),
                list(cfg["task"].get("plan", [])),
            )
        compiled, sched, template = compiled_of[run_dir]
        if "verifier" in want:
            out["verifier"].extend(verifier_samples(path))
        if "scheduler" in want:
            out["scheduler"].extend(scheduler_samples(path, compiled, sched))
        if "planner" in want:
            out["planner"].extend(planner_samples(path, template=template))
    if "planner" in want and out["planner"]:
        budgets = chunk_budgets([p for _, p in pairs])
        for s in out["planner"]:
            s.budgets = [budgets.get(t.split()[0].lower(), 0) for t in s.plan]
    return out


def iter_json(samples: Iterable[SchedulerSample]) -> Iterator[str]:
    """Scheduler samples as JSON lines (Ψ is JSON-ready)."""
    for s in samples:
        yield json.dumps(
            {"step": s.step, "context": s.context, "decision": s.decision, "label": s.label, "blocked": s.blocked}, default=str
        )
