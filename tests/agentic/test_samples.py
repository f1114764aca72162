"""Samples for every component equal what the deployed component received at that step (real toy-world loop)."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from engine import ConfigError, TraceWriter, build_loop, compose, validate_config
from learning.agentic.samples import chunk_budgets, planner_samples, samples_from_runs, scheduler_samples, verifier_samples
from tests.agentic.conftest import DROP


class RecScheduler:
    """Records Ψ exactly as the wrapped scheduler could see it, then lets it decide."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.seen = inner, []

    def reset(self, seed: int) -> None:
        self.inner.reset(seed)

    def propose(self, view: Any) -> Any:
        self.seen.append((view.step, copy.deepcopy(view.context()), [d.label() for d in view.admissible]))
        return self.inner.propose(view)


class RecVerifier:
    """Records every VerifyRequest (the privileged ``world`` excepted) and the verdict given."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.seen = inner, []
        self.needs_world = inner.needs_world

    def verify(self, request: Any) -> Any:
        verdict = self.inner.verify(request)
        self.seen.append((request, verdict))
        return verdict


class RecPlanner:
    """Records the planner's inputs and its plan."""

    def __init__(self, inner: Any) -> None:
        self.inner, self.seen = inner, []

    def plan(self, instruction: str, template: Any, observation: Any) -> Any:
        plan = self.inner.plan(instruction, template, observation)
        self.seen.append((instruction, {k: np.array(v) for k, v in observation.items()}, [s.text for s in plan]))
        return plan


def _live_episode(tmp: Path, overrides: list[str], seed: int) -> tuple[Any, Path, RecScheduler, RecVerifier, RecPlanner]:
    v = validate_config(compose(overrides))
    loop, _ = build_loop(v)
    sched, ver, plan = RecScheduler(loop.scheduler), RecVerifier(loop.components["verifier"]), RecPlanner(loop.components["planner"])
    loop.scheduler, loop.components["verifier"], loop.components["planner"] = sched, ver, plan
    path = tmp / "traces" / "episode_0000.jsonl"
    writer = TraceWriter(path, values=True, inline_max=4)
    try:
        loop.run_episode(seed, observers=[writer])
    finally:
        writer.close()
    return v, path, sched, ver, plan


def _json(x: Any) -> Any:
    return json.loads(json.dumps(x, default=lambda o: o.tolist() if isinstance(o, np.ndarray) else repr(o)))


@pytest.mark.parametrize("overrides", [[DROP.replace("probability: 0.5", "probability: 1.0")], ["faults=[{kind: nan_chunk, at_chunk: 2}]"]])
def test_samples_equal_what_each_component_received(tmp_path: Path, overrides: list[str]) -> None:
    v, path, sched, ver, plan = _live_episode(tmp_path, ["+experiment=toy", *overrides], seed=7)
    s_samples = scheduler_samples(path, v.compiled, "rule")
    assert len(s_samples) == len(sched.seen) > 20
    for s, (step, ctx, admissible) in zip(s_samples, sched.seen, strict=True):
        assert s.step == step
        assert s.admissible == admissible
        assert s.context == _json(ctx)  # Ψ rebuilt from the trace is the Ψ the scheduler saw
    v_samples = verifier_samples(path)
    assert len(v_samples) == len(ver.seen) > 4
    labels = set()
    for s, (req, verdict) in zip(v_samples, ver.seen, strict=True):
        assert s.subgoal == req.subgoal.text and s.subgoal_index == req.subgoal_index and s.chunks_on_subgoal == req.chunks_on_subgoal
        assert s.plan == [p.text for p in req.plan] and s.instruction == req.instruction
        assert sorted(s.observation) == sorted(req.observation)
        for k, a in req.observation.items():
            np.testing.assert_array_equal(s.observation[k], np.asarray(a))
        assert (s.route, s.done, s.failure) == (verdict.route, verdict.done, verdict.failure)
        labels.add(s.label)
    p_samples = planner_samples(path)
    assert [(p.instruction, p.plan) for p in p_samples] == [(i, pl) for i, _, pl in plan.seen]
    for p, (_, obs, _) in zip(p_samples, plan.seen, strict=True):
        assert sorted(p.observation) == sorted(obs)
        for k in obs:
            np.testing.assert_array_equal(p.observation[k], obs[k])
    if "drop_held" in overrides[0]:
        assert "object_dropped" in labels  # the fault shows up as the oracle's failure verdict


def test_blocked_decisions_are_negatives_with_codes(tmp_path: Path) -> None:
    v, path, sched, _, _ = _live_episode(tmp_path, ["+experiment=toy", "scheduler=random", "loop.budgets.steps=80"], seed=3)
    from engine import read_trace
    from engine.runtime.events import DecisionBlocked

    blocked = {e.step: e.code for e in read_trace(path).events if isinstance(e, DecisionBlocked) and not e.code.startswith("chunk_")}
    samples = scheduler_samples(path, v.compiled, "random")
    assert blocked, "the random scheduler proposes decisions the guards refuse"
    assert {s.step: s.blocked for s in samples if s.blocked} == blocked
    for s, (_, ctx, _) in zip(samples, sched.seen, strict=True):
        assert s.context == _json(ctx)


def test_samples_of_runs_and_chunk_budgets(toy_runs: dict[str, Path]) -> None:
    out = samples_from_runs([toy_runs["clean"], toy_runs["drop"]])
    assert {len(out[k]) > 0 for k in ("verifier", "scheduler", "planner")} == {True}
    assert all(s.scheduler == "rule" for s in out["scheduler"])
    budgets = chunk_budgets(sorted((toy_runs["clean"] / "traces").glob("*.jsonl")))
    assert set(budgets) == {"approach", "grasp", "carry", "release", "retreat"}
    assert all(1 <= b <= 6 for b in budgets.values())
    p = out["planner"][0]
    assert len(p.budgets) == len(p.plan) and all(b > 0 for b in p.budgets)


def test_corrupt_trace_is_a_one_line_error(tmp_path: Path) -> None:
    bad = tmp_path / "episode_0000.jsonl"
    bad.write_text('{"type": "decision", "step": 0}\nnot json\n', encoding="utf-8")
    with pytest.raises(ConfigError) as e:
        verifier_samples(bad)
    assert "trace: unreadable" in str(e.value) and "\n" not in str(e.value)
    with pytest.raises(ConfigError, match="no such run dir"):
        samples_from_runs([tmp_path / "nope"])
