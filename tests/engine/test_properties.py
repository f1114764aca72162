"""Property tests: whatever a scheduler proposes, no skill runs and no action executes unless every guard
held, and no stale artifact ever authorizes an action. Checked by an auditor that re-derives the contract
independently of ``engine.runtime.guards`` at the moment a skill starts and at every ``env.step``."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from engine.compile.compiled import CompiledLoop
from engine.record.trace import TraceWriter, read_trace
from engine.runtime.artifacts import stamp_of
from engine.runtime.events import DecisionMade, SkillRan
from engine.runtime.faults import FaultKind, FaultSpec, with_faults
from engine.runtime.guards import ADVANCE, FINISH, g_advance, g_finish, run_skill, skill_precondition
from engine.runtime.loop import AgentLoop
from engine.testing.doubles import ToyEnv, ToyExpert, ToyOracle
from tests.helpers import TOY, Recorder, consistent, fresh, planner, scheduler, validated

V = validated(TOY + ["loop.budgets.steps=160"])


class Auditor:
    def __init__(self, compiled: CompiledLoop) -> None:
        self.compiled = compiled
        self.violations: list[str] = []
        self.skill_runs = 0
        self.actions = 0
        self.state: Any = None
        self._chunk_version, self._chunk_start, self._index = -1, -1, 0

    def wrap(self) -> CompiledLoop:
        skills = {n: dataclasses.replace(s, fn=self._wrapped(s.fn)) for n, s in self.compiled.skills.items()}
        return dataclasses.replace(self.compiled, skills=skills)

    def _wrapped(self, fn: Any) -> Any:
        def audited(ctx: Any, **payload: Any) -> Any:
            self.state = ctx._state
            self._check_skill(ctx)
            return fn(ctx, **payload)

        return audited

    def _check_skill(self, ctx: Any) -> None:
        self.skill_runs += 1
        state, skill = ctx._state, ctx.skill
        if state.phase not in skill.phases or skill.name not in self.compiled.phases[state.phase].skills:
            self.violations.append(f"{skill.name} ran in phase {state.phase}")
        for kind, must in skill.reads:
            if not state.store.has(kind) or (must and not fresh(state.store, kind)):
                self.violations.append(f"{skill.name} ran without fresh {kind}")
        for check in skill.requires:
            ok = fresh(state.store, check.kind) if check.kind else check.predicate(state, **check.args)
            if not ok:
                self.violations.append(f"{skill.name} ran with {check.label} unmet")

    def check_action(self, env: ToyEnv, action: np.ndarray) -> None:
        self.actions += 1
        store = self.state.store
        art = store.get("action_chunk")
        if art is None or not consistent(store, "action_chunk"):
            self.violations.append("an action ran without a current chunk")
            return
        chunk = art.value.actions
        if not (0 < chunk.shape[0] <= 32 and np.isfinite(chunk).all() and (np.abs(chunk) <= 1 + 1e-6).all()):
            self.violations.append("an action ran from an invalid chunk")
        for dep in ("subgoal", "observation"):
            if not consistent(store, dep):
                self.violations.append(f"an action ran with a stale {dep}")
        if art.version != self._chunk_version:  # the first action of a new chunk
            self._chunk_version, self._chunk_start, self._index = art.version, env.steps, 0
        if not np.array_equal(chunk[self._index], action):
            self.violations.append("an action ran that is not the next action of the checked chunk")
        self._index += 1
        obs = store.get("observation")
        if stamp_of(obs.value) != self._chunk_start:
            self.violations.append("an action ran from a chunk computed on a stale observation")


class GuardAgreement:
    """Wraps a scheduler: every admissible set it is offered is exactly the decisions whose guard, asked for its
    reason, would let them through (the set is computed without building refusals; the guards build them)."""

    def __init__(self, inner: Any, compiled: CompiledLoop) -> None:
        self.inner, self.compiled = inner, compiled
        self.loop: Any = None  # set once the loop exists
        self.disagreements: list[str] = []
        self.checked = 0

    def propose(self, view: Any) -> Any:
        state = self.loop._episode.state
        held = [
            run_skill(n) for n in self.compiled.phases[state.phase].skills if skill_precondition(self.compiled.skills[n], state) is None
        ]
        held += [d for d, g in ((ADVANCE, g_advance), (FINISH, g_finish)) if g(self.compiled, state) is None]
        self.checked += 1
        if tuple(held) != view.admissible:
            self.disagreements.append(f"step {state.step} in {state.phase}: offered {view.admissible}, guards hold for {held}")
        return self.inner.propose(view)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)


class AuditedEnv(ToyEnv):
    auditor: Auditor

    def step(self, action: np.ndarray) -> None:
        self.auditor.check_action(self, action)
        super().step(action)


FAULTS = st.lists(st.sampled_from([k.value for k in FaultKind if k is not FaultKind.diverge]), max_size=3)  # the toy world cannot diverge


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), p_admissible=st.floats(0.0, 1.0), faults=FAULTS)
def test_no_skill_or_action_without_every_guard(seed: int, p_admissible: float, faults: list[str]) -> None:
    auditor = Auditor(V.compiled)
    env = AuditedEnv(V.task)
    env.auditor = auditor
    sched = GuardAgreement(scheduler("random", V.compiled, seed, p_admissible=p_admissible, p_finish=0.01), V.compiled)
    actor, world, injector = with_faults(ToyExpert(8), env, [FaultSpec(kind=k, probability=0.5, times=2) for k in faults], seed)
    loop = AgentLoop(auditor.wrap(), world, sched, actor=actor, verifier=ToyOracle(), planner=planner(), strict=True)
    sched.loop = loop
    injector.on_fire = loop.note_fault
    rec = Recorder()
    loop.run_episode(seed, observers=[rec])
    assert auditor.violations == []
    assert sched.checked > 0 and sched.disagreements == []
    # every skill that ran was proposed from the admissible set of its step
    proposals = {e.step: e for e in rec.events if isinstance(e, DecisionMade)}
    for ran in (e for e in rec.events if isinstance(e, SkillRan)):
        d = proposals[ran.step]
        assert f"run:{ran.skill}" in d.admissible and d.decision["skill"] == ran.skill


def _normal(data: Any) -> Any:
    return json.loads(json.dumps(data, default=lambda o: o.tolist() if hasattr(o, "tolist") else repr(o)))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 10_000))
def test_trace_round_trips(tmp_path: Path, seed: int) -> None:
    env = ToyEnv(V.task)
    sched = scheduler("random", V.compiled, seed, p_admissible=0.8)
    loop = AgentLoop(V.compiled, env, sched, actor=ToyExpert(8), verifier=ToyOracle(), planner=planner())
    rec = Recorder()
    path = tmp_path / f"trace_{seed}.jsonl"
    writer = TraceWriter(path, inline_max=4)  # small: exercise the array sidecar too
    loop.run_episode(seed, observers=[rec, writer])
    writer.close()
    trace = read_trace(path)
    assert not trace.truncated and trace.header.seed == seed
    assert len(trace.events) == len(rec.events) - 1
    for live, back in zip(rec.events[1:], trace.events, strict=True):
        assert type(live) is type(back)
        a, b = live.to_dict(), back.to_dict()
        a.pop("value", None)
        value = b.pop("value", None)
        assert _normal(a) == _normal(b)
        if value is not None and getattr(live, "kind", None) == "action_chunk":
            assert np.array_equal(trace.value(back)["actions"], live.value.actions)
