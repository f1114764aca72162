"""The compact context Ψ: content, bounded history, prompt text, and replay from a trace."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from engine.record.trace import TraceWriter, read_trace
from engine.runtime.context import replay, to_prompt
from engine.runtime.loop import AgentLoop
from engine.testing.doubles import ToyEnv, ToyExpert, ToyOracle
from tests.helpers import TOY, Wrapped, planner, scheduler, validated


class Recording(Wrapped):
    """A rule scheduler that also records the context it was shown at every step."""

    def __init__(self, compiled: Any) -> None:
        super().__init__(scheduler("rule", compiled))
        self.contexts: list[dict[str, Any]] = []

    def propose(self, view: Any) -> Any:
        self.contexts.append(view.context())
        return super().propose(view)


def run(tmp_path: Path, overrides: list[str] | None = None) -> tuple[Recording, Path, Any]:
    v = validated(TOY + list(overrides or []))
    sched = Recording(v.compiled)
    loop = AgentLoop(v.compiled, ToyEnv(v.task), sched, actor=ToyExpert(8), verifier=ToyOracle(), planner=planner())
    path = tmp_path / "t.jsonl"
    writer = TraceWriter(path)
    loop.run_episode(3, observers=[writer])
    writer.close()
    return sched, path, v


def test_context_holds_plan_subgoal_artifacts_and_bounded_history(tmp_path: Path) -> None:
    sched, _, v = run(tmp_path, ["loop.context.history=4"])
    last = sched.contexts[-1]
    assert last["instruction"] == "put the red disc in the green zone"
    assert [p["status"] for p in last["plan"]] == ["done", "done", "done", "done", "active"]
    assert last["subgoal"] == {"index": 4, "text": "retreat red_disc"}
    assert last["artifacts"]["observation"]["fresh"] is True
    assert last["artifacts"]["action_chunk"]["fresh"] is False
    assert len(last["history"]) == 4 and sum(last["history_dropped"].values()) == len(sched.contexts) - 1 - 4
    assert last["budgets"]["steps"] == {"used": len(sched.contexts) - 1, "limit": v.compiled.budgets["steps"]}
    assert "admissible" in last
    json.dumps(last)  # JSON-able: no arrays, no objects


def test_prompt_text_shows_the_same_content(tmp_path: Path) -> None:
    sched, _, _ = run(tmp_path)
    text = to_prompt(sched.contexts[-1])
    assert "Task: put the red disc in the green zone" in text
    assert "[>] 4. retreat red_disc" in text and "[x] 0. approach red_disc" in text
    assert "action_chunk v" in text and "STALE" in text


def test_replaying_a_trace_rebuilds_exactly_the_live_contexts(tmp_path: Path) -> None:
    sched, path, v = run(tmp_path)
    trace = read_trace(path)
    rebuilt = [ctx for ctx, _ in replay(v.compiled, [trace.header, *trace.events])]
    assert len(rebuilt) == len(sched.contexts)
    assert rebuilt == json.loads(json.dumps(sched.contexts))
