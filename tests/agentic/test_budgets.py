"""Planner-set chunk budgets: a subgoal's own budget (set by the planner, carried in the plan) is what the loop's
chunk budget allows on it; without one the loop's declared ``chunks_per_subgoal`` holds. Budgets from a file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest

from engine import ConfigError, build_loop, compose, validate_config
from engine.runtime.events import ArtifactWritten, ChunkExecuted, FailureRecorded


class _Events:
    def __init__(self) -> None:
        self.events: list[Any] = []

    def on_event(self, ev: Any) -> None:
        self.events.append(ev)


def _episode(overrides: list[str], seed: int = 0) -> tuple[Any, list[Any]]:
    loop, comps = build_loop(validate_config(compose(["+experiment=toy", "run.progress=false", *overrides])))
    rec = _Events()
    try:
        result = loop.run_episode(seed, episode=0, observers=[rec])
    finally:
        comps.env.close()
    return result, rec.events


def _exhaustions(events: list[Any]) -> list[tuple[str, int]]:
    """(active subgoal text, chunks run on it) at every budget_exhausted failure of the chunk budget."""
    out, text, chunks = [], "", 0
    for ev in events:
        if isinstance(ev, ArtifactWritten) and ev.kind == "subgoal":
            text, chunks = (ev.summary or {}).get("text", ""), 0
        elif isinstance(ev, ChunkExecuted):
            chunks += 1
        elif isinstance(ev, FailureRecorded) and ev.code == "budget_exhausted" and "chunks_per_subgoal" in ev.message:
            out.append((text, chunks))
    return out


def test_the_plan_budget_stops_the_subgoal_and_recovers() -> None:
    # carry takes 2 chunks in the toy world; a plan budget of 1 spends the chunk budget after its first chunk.
    _, free = _episode([])
    assert _exhaustions(free) == []
    result, events = _episode(["planner.budgets={carry: 1}"])
    hits = _exhaustions(events)
    assert hits and all(text.startswith("carry") and n == 1 for text, n in hits)
    plans = [ev.summary for ev in events if isinstance(ev, ArtifactWritten) and ev.kind == "plan" and ev.producer == "build_plan"]
    assert plans[0]["budgets"] == [None, None, 1, None, None]  # the plan carries the budgets
    assert result.to_summary()["recoveries"] >= 1  # the continue route's on_exhausted sends the loop to recover


def test_without_a_plan_budget_the_loop_budget_holds() -> None:
    _, events = _episode(["loop.budgets.chunks_per_subgoal=1"])
    assert [t for t, _ in _exhaustions(events)] and all(n == 1 for _, n in _exhaustions(events))
    # a plan budget above the loop's replaces it for the subgoals it names
    budgets = "planner.budgets={approach: 3, grasp: 3, carry: 3, release: 3, retreat: 3}"
    result, events = _episode(["loop.budgets.chunks_per_subgoal=1", budgets])
    assert _exhaustions(events) == [] and result.success


def test_psi_shows_the_active_subgoals_budget() -> None:
    from engine.runtime.context import replay

    v = validate_config(compose(["+experiment=toy", "planner.budgets={carry: 1}"]))
    _, events = _episode(["planner.budgets={carry: 1}"])
    limits = {(c["subgoal"] or {}).get("text"): c["budgets"]["chunks_per_subgoal"]["limit"] for c, _ in replay(v.compiled, events)}
    assert limits["carry red_disc to green_zone"] == 1 and limits["approach red_disc"] == 6


def test_budget_files_and_bad_input(tmp_path: Path) -> None:
    from policies.planners import BUDGETS_FORMAT, TemplatePlanner, load_budgets

    good = tmp_path / "budgets.json"
    good.write_text(json.dumps({"format": BUDGETS_FORMAT, "budgets": {"carry": 4, "lower brick onto pedestal": 2}}))
    budgets = load_budgets(str(good))
    assert load_budgets(str(tmp_path)) == budgets  # a dir holding budgets.json
    plan = TemplatePlanner(budgets).plan("", ["carry a to b", "lower brick onto pedestal", "lower brick"], {})
    assert [s.budget for s in plan] == [4, 2, None]  # full text first, then the verb, else the loop's
    with pytest.raises(ConfigError, match="planner.budgets.*no such budgets file"):
        load_budgets(str(tmp_path / "missing.json"))
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"budgets": {"carry": 2}}))
    with pytest.raises(ConfigError, match="format"):
        load_budgets(str(bad))
    bad.write_text(json.dumps({"format": BUDGETS_FORMAT, "budgets": {"carry": 0}}))
    with pytest.raises(ConfigError, match="budgets.carry"):
        load_budgets(str(bad))
    with pytest.raises(ConfigError, match="planner"):
        validate_config(compose(["+experiment=toy", "planner.budgets={carry: 0}"]))
