"""The AgentLoop on the toy world: episodes, failure mapping, infra vs agent, budgets, faults, crashes."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from engine.runtime.decisions import AdvanceStage, FinishRun, RunSkill
from engine.runtime.events import DecisionBlocked, FailureRecorded, FaultInjected, SkillRan
from engine.runtime.faults import FaultInjector, FaultSpec
from engine.runtime.loop import AgentLoop
from engine.app.runner import build_loop
from policies.schedulers import ReplayScheduler, RuleScheduler
from engine.testing.doubles import QueueVerifier, ToyEnv, ToyExpert, ToyOracle, validate_toy_task
from engine.record.trace import TraceWriter, read_trace
from tests.conftest import TOY, compose, validated


class Recorder:
    """Keeps every event."""

    def __init__(self) -> None:
        self.events: list[Any] = []

    def on_event(self, ev: Any) -> None:
        self.events.append(ev)

    def of(self, cls: type) -> list[Any]:
        return [e for e in self.events if isinstance(e, cls)]


class CheckedEnv(ToyEnv):
    """Records every action that reaches the world."""

    def __init__(self, task: Any) -> None:
        super().__init__(task)
        self.actions: list[np.ndarray] = []

    def step(self, action: np.ndarray) -> None:
        self.actions.append(np.array(action))
        super().step(action)


def toy_loop(overrides: list[str] | None = None, *, verifier: Any = None, scheduler: Any = None, faults: list[dict] | None = None) -> tuple[AgentLoop, CheckedEnv]:
    v = validated(TOY + list(overrides or []))
    env = CheckedEnv(v.task)
    injector = FaultInjector([FaultSpec(**f) for f in faults]) if faults else None
    loop = AgentLoop(v.compiled, env, scheduler or RuleScheduler(v.compiled), actor=ToyExpert(8), verifier=verifier or ToyOracle(), planner=_planner(), faults=injector)
    return loop, env


def _planner() -> Any:
    from policies.planners import TemplatePlanner

    return TemplatePlanner()


@pytest.mark.parametrize("task", ["toy_pick", "toy_sort"])
def test_rule_scheduler_solves_toy_tasks(task: str) -> None:
    v = validated(TOY + [f"task={task}"])
    loop, c = build_loop(v)
    for seed in range(3):
        r = loop.run_episode(seed)
        assert r.success and r.reason == "finish", (seed, r.reason)
        assert r.stats["blocked"] == 0 and r.stats["infra_failures"] == 0
        assert r.subgoals_done == r.subgoals_total == len(v.task.plan)


def test_episode_is_deterministic_per_seed() -> None:
    loop, env = toy_loop()
    a = loop.run_episode(5)
    first = [x.copy() for x in env.actions]
    env.actions.clear()
    b = loop.run_episode(5)
    assert a.env_steps == b.env_steps and len(first) == len(env.actions)
    assert all(np.array_equal(x, y) for x, y in zip(first, env.actions, strict=True))


@pytest.mark.parametrize(
    ("kind", "code"),
    [("nan_chunk", "chunk_nonfinite"), ("inf_chunk", "chunk_nonfinite"), ("wrong_shape_chunk", "chunk_schema"), ("long_chunk", "chunk_horizon"), ("empty_chunk", "chunk_horizon"), ("out_of_bounds_chunk", "chunk_bounds")],
)
def test_bad_chunks_are_rejected_before_the_world_sees_them(kind: str, code: str) -> None:
    loop, env = toy_loop(faults=[{"kind": kind, "at_chunk": 2}])
    rec = Recorder()
    result = loop.run_episode(0, observers=[rec])
    blocked = [e for e in rec.of(DecisionBlocked) if e.code.startswith("chunk_")]
    assert [e.code for e in blocked] == [code]
    assert [e.kind for e in rec.of(FaultInjected)] == [kind]
    for a in env.actions:  # nothing malformed reached the world
        assert a.shape == (3,) and np.isfinite(a).all() and (np.abs(a) <= 1).all()
    assert result.success, "recovery retries the subgoal with a good chunk"
    assert result.stats["failures_by_code"].get("chunk_rejected") == 1


def test_stale_observation_never_authorizes_an_action() -> None:
    loop, env = toy_loop(faults=[{"kind": "stale_observation", "times": 3}])
    rec = Recorder()
    result = loop.run_episode(0, observers=[rec])
    assert len(rec.of(FaultInjected)) == 3
    assert result.success
    # every chunk was computed from an observation captured at the env step it started from
    from engine.runtime.events import ArtifactWritten, ChunkExecuted

    last_obs_step = None
    for ev in rec.events:
        if isinstance(ev, ArtifactWritten) and ev.kind == "observation":
            last_obs_step = ev.value.step
        if isinstance(ev, ChunkExecuted):
            assert last_obs_step == ev.env_steps - ev.executed


def test_dropped_object_is_detected_and_regrasped() -> None:
    faults = [{"kind": "drop_held", "on_verb": "carry", "chunk_on_subgoal": 1}]
    loop, _ = toy_loop(faults=faults)
    rec = Recorder()
    result = loop.run_episode(0, observers=[rec])
    assert result.success
    assert result.stats["failures_by_code"].get("object_dropped") == 1
    assert result.stats["routes"].get("regrasp") == 1
    assert result.subgoals_total == 5 + 2  # approach and grasp inserted again before carry


def test_without_recovery_a_drop_fails_the_episode() -> None:
    faults = [{"kind": "drop_held", "on_verb": "carry", "chunk_on_subgoal": 1}]
    loop, _ = toy_loop(["loop.skills.recover.params.strategies.object_dropped=abort"], faults=faults)
    result = loop.run_episode(0)
    assert not result.success and result.reason == "abort"


def test_verifier_budget_exhaustion_falls_back_to_recovery_with_evidence() -> None:
    loop, _ = toy_loop(["loop.budgets.chunks_per_subgoal=2", "loop.budgets.recoveries=1"], verifier=QueueVerifier(["continue"] * 50, default="continue"))
    rec = Recorder()
    result = loop.run_episode(0, observers=[rec])
    codes = [e.code for e in rec.of(FailureRecorded)]
    assert codes[0] == "budget_exhausted"
    assert result.reason == "abort"  # the recovery budget (1) is spent too: continue -> recover -> abort
    assert result.stats["chunks"] == 4  # 2 chunks, retry, 2 chunks


def test_replayed_decisions_are_guarded_with_typed_codes() -> None:
    decisions = [
        AdvanceStage(),  # observe has no evidence yet
        RunSkill("execute_chunk"),  # not a skill of observe
        RunSkill("capture_observation", phase="plan"),  # wrong stage
        RunSkill("ground_objects"),  # its input does not exist yet
        RunSkill("capture_observation"),
        RunSkill("ground_objects", {"bogus": 1}),  # payload for a skill that takes none
        RunSkill("nope"),
        "not a decision",
        FinishRun("done"),
    ]
    loop, env = toy_loop(scheduler=ReplayScheduler(decisions))  # type: ignore[arg-type]
    rec = Recorder()
    result = loop.run_episode(0, observers=[rec])
    assert [e.code for e in rec.of(DecisionBlocked)] == ["exit_unmet", "not_admissible", "wrong_phase", "missing_input", "bad_payload", "unknown_skill", "invalid_decision"]
    assert [e.skill for e in rec.of(SkillRan)] == ["capture_observation"]
    assert result.reason == "finish" and env.actions == []
    assert rec.of(DecisionBlocked)[0].admissible == ["run:capture_observation", "finish"]


def test_failure_mapping_infra_versus_agent_and_crashing_skills() -> None:
    loop, _ = toy_loop(
        [
            "loop.skills.ground_objects.fn=scripted",
            "+loop.skills.ground_objects.params.script=[fail:grounding_failed,ok]",
            "loop.skills.ground_objects.failures.grounding_failed.route=null",
            "loop.skills.update_world_state.fn=scripted",
            "+loop.skills.update_world_state.params.script=[infra:sensor_down,raise,ok]",
        ]
    )
    rec = Recorder()
    result = loop.run_episode(0, observers=[rec])
    failures = [(e.code, e.infra) for e in rec.of(FailureRecorded)]
    assert failures == [("grounding_failed", False), ("sensor_down", True), ("skill_exception", True)]
    assert result.stats["infra_failures"] == 2 and result.stats["agent_failures"] == 1
    assert result.reason == "finish" and result.success  # the loop went on after every failure


def test_step_budget_ends_the_episode() -> None:
    loop, _ = toy_loop(["loop.budgets.steps=5"])
    result = loop.run_episode(0)
    assert result.reason == "budget:steps" and result.stats["decisions"] == 5


def test_a_scheduler_that_fails_ends_the_episode_as_infrastructure(tmp_path: Any) -> None:
    class Down(RuleScheduler):
        def propose(self, view: Any) -> Any:
            if view.step == 12:
                raise ConnectionError("policy server unreachable")
            return super().propose(view)

    v = validated(TOY)
    loop, _ = toy_loop(scheduler=Down(v.compiled))
    writer = TraceWriter(tmp_path / "t.jsonl")
    result = loop.run_episode(0, observers=[writer])
    writer.close()
    assert result.reason == "infra" and result.stats["infra_by_code"] == {"scheduler_failed": 1}
    trace = read_trace(tmp_path / "t.jsonl")
    assert trace.end.reason == "infra" and trace.of_type(FailureRecorded)[-1].message == "ConnectionError: policy server unreachable"


def test_a_killed_run_leaves_readable_traces_and_resumes(tmp_path: Any) -> None:
    """SIGKILL mid-run: every trace reads back (the last one as a prefix), summary.json is intact, a rerun resumes."""
    import json
    import signal
    import subprocess
    import sys
    import time
    from pathlib import Path

    esk = str(Path(sys.executable).parent / "esk")
    cmd = [esk, "run", "task=put_box_in_zone", "run.episodes=40", f"hydra.run.dir={tmp_path}"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((tmp_path / "traces").glob("*.jsonl"))) < 3:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    traces = sorted((tmp_path / "traces").glob("*.jsonl"))
    assert len(traces) >= 3
    for path in traces:
        read_trace(path)  # never raises: at worst a truncated prefix
    summary = json.loads((tmp_path / "summary.json").read_text())  # never half-written
    assert not summary["complete"] and {e["episode"] for e in summary["episodes"]} <= set(range(len(traces)))
    rerun = subprocess.run([*cmd[:3], "run.episodes=" + str(len(traces)), cmd[4]], capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    final = json.loads((tmp_path / "summary.json").read_text())
    assert [e["episode"] for e in final["episodes"]] == list(range(len(traces))) and final["complete"]
    assert all(read_trace(p).end is not None for p in traces)  # the interrupted episode was run again, from its start


def test_task_validation_names_the_key() -> None:
    data = dict(compose(TOY)["task"])
    data.pop("world")
    data["success"] = {"red_disc": "gren_zone"}
    from engine.errors import ConfigError

    with pytest.raises(ConfigError) as err:
        validate_toy_task(data)
    assert err.value.one_line() == "task.success.red_disc: unknown name 'gren_zone'; did you mean 'green_zone'?"


def test_every_failure_gets_its_own_recovery() -> None:
    """The recovery artifact depends on the failure evidence: a second drop is recovered like the first."""
    loop, _ = toy_loop(faults=[{"kind": "drop_held", "on_verb": "carry", "times": 2}])
    result = loop.run_episode(0)
    assert result.stats["faults"] == {"drop_held": 2} and result.stats["routes"].get("regrasp") == 2
    assert result.stats["recoveries"] == 2 and result.success
