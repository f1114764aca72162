"""The AgentLoop on the toy world: episodes, failure mapping, infra vs agent, budgets, faults, crashes."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from engine.app.runner import build_loop
from engine.record.trace import TraceWriter, read_trace
from engine.runtime.decisions import AdvanceStage, FinishRun, RunSkill
from engine.runtime.events import DecisionBlocked, DecisionMade, FailureRecorded, FaultInjected, SkillRan
from engine.runtime.faults import FaultSpec, with_faults
from engine.runtime.loop import AgentLoop
from engine.testing.doubles import QueueVerifier, ToyEnv, ToyExpert, ToyOracle, validate_toy_task
from engine.types import ActReply
from tests.helpers import TOY, Recorder, Wrapped, compose, planner, scheduler, validated


class CheckedEnv(ToyEnv):
    """Records every action that reaches the world."""

    def __init__(self, task: Any) -> None:
        super().__init__(task)
        self.actions: list[np.ndarray] = []

    def step(self, action: np.ndarray) -> None:
        self.actions.append(np.array(action))
        super().step(action)


def toy_loop(
    overrides: list[str] | None = None, *, verifier: Any = None, scheduler: Any = None, faults: list[dict] | None = None
) -> tuple[AgentLoop, CheckedEnv]:
    v = validated(TOY + list(overrides or []))
    env = CheckedEnv(v.task)
    actor: Any = ToyExpert(8)
    world: Any = env
    if faults:
        actor, world, injector = with_faults(actor, env, [FaultSpec(**f) for f in faults], 0)
    loop = AgentLoop(
        v.compiled,
        world,
        scheduler or globals()["scheduler"]("rule", v.compiled),
        actor=actor,
        verifier=verifier or ToyOracle(),
        planner=_planner(),
        strict=True,
    )
    if faults:
        injector.on_fire = loop.note_fault
    return loop, env


def _planner() -> Any:
    return planner()


@pytest.mark.parametrize("task", ["toy_pick", "toy_sort"])
def test_rule_scheduler_solves_toy_tasks(task: str) -> None:
    v = validated(TOY + [f"task={task}"])
    loop, _ = build_loop(v)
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
    [
        ("nan_chunk", "chunk_nonfinite"),
        ("inf_chunk", "chunk_nonfinite"),
        ("wrong_shape_chunk", "chunk_schema"),
        ("long_chunk", "chunk_horizon"),
        ("empty_chunk", "chunk_horizon"),
        ("out_of_bounds_chunk", "chunk_bounds"),
    ],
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
    loop, _ = toy_loop(faults=[{"kind": "stale_observation", "times": 3}])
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
    assert result.stats["failures_by_verb"] == {"carry object_dropped": 1}  # where it struck
    assert result.stats["routes"].get("regrasp") == 1
    assert result.subgoals_total == 5 + 2  # approach and grasp inserted again before carry


def test_without_recovery_a_drop_fails_the_episode() -> None:
    faults = [{"kind": "drop_held", "on_verb": "carry", "chunk_on_subgoal": 1}]
    loop, _ = toy_loop(["loop.skills.recover.params.strategies.object_dropped=abort"], faults=faults)
    result = loop.run_episode(0)
    assert not result.success and result.reason == "abort"


def test_verifier_budget_exhaustion_falls_back_to_recovery_with_evidence() -> None:
    loop, _ = toy_loop(
        ["loop.budgets.chunks_per_subgoal=2", "loop.budgets.recoveries=1"], verifier=QueueVerifier(["continue"] * 50, default="continue")
    )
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

    class Replay:  # proposes the list as given, junk included
        def __init__(self) -> None:
            self.queue = list(decisions)

        def propose(self, view: Any) -> Any:
            return self.queue.pop(0) if self.queue else FinishRun()

    loop, env = toy_loop(scheduler=Replay())
    rec = Recorder()
    result = loop.run_episode(0, observers=[rec])
    assert [e.code for e in rec.of(DecisionBlocked)] == [
        "exit_unmet",
        "not_admissible",
        "wrong_phase",
        "missing_input",
        "bad_payload",
        "unknown_skill",
        "invalid_decision",
    ]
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
            "run.strict=false",
        ]
    )
    loop.strict = False  # users' default: an unmapped crash is an infra failure and the loop goes on
    rec = Recorder()
    result = loop.run_episode(0, observers=[rec])
    failures = [(e.code, e.infra) for e in rec.of(FailureRecorded)]
    assert failures == [("grounding_failed", False), ("sensor_down", True), ("skill_exception", True)]
    assert result.stats["infra_failures"] == 2 and result.stats["agent_failures"] == 1
    assert result.reason == "finish" and result.success  # the loop went on after every failure


def test_strict_mode_reraises_a_skills_unmapped_exception() -> None:
    """With ``run.strict`` (on in the test suite) a bug in a skill fails the run instead of passing as infra."""
    loop, _ = toy_loop(["loop.skills.update_world_state.fn=scripted", "+loop.skills.update_world_state.params.script=[raise]"])
    assert loop.strict
    with pytest.raises(RuntimeError, match="scripted crash"):
        loop.run_episode(0)
    # a failure the contract knows (SkillFailure / InfraFailure) is still evidence, not an exception
    loop, _ = toy_loop(
        ["loop.skills.update_world_state.fn=scripted", "+loop.skills.update_world_state.params.script=[infra:sensor_down,ok]"]
    )
    assert loop.run_episode(0).success


def test_step_budget_ends_the_episode() -> None:
    loop, _ = toy_loop(["loop.budgets.steps=5"])
    result = loop.run_episode(0)
    assert result.reason == "budget:steps" and result.stats["decisions"] == 5


def test_a_scheduler_that_fails_ends_the_episode_as_infrastructure(tmp_path: Any) -> None:
    class Down(Wrapped):
        def propose(self, view: Any) -> Any:
            if view.step == 12:
                raise ConnectionError("policy server unreachable")
            return super().propose(view)

    v = validated(TOY)
    loop, _ = toy_loop(scheduler=Down(scheduler("rule", v.compiled)))
    writer = TraceWriter(tmp_path / "t.jsonl")
    result = loop.run_episode(0, observers=[writer])
    writer.close()
    assert result.reason == "infra" and result.stats["infra_by_code"] == {"scheduler_failed": 1}
    trace = read_trace(tmp_path / "t.jsonl")
    assert trace.end.reason == "infra" and trace.of_type(FailureRecorded)[-1].message == "ConnectionError: policy server unreachable"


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


class LaggingActor:
    """Answers every request with the chunk it computed for its previous request (a slow or caching server)."""

    needs_world = True

    def __init__(self, inner: Any) -> None:
        self.inner = inner
        self.previous: Any = None
        self.replies = 0

    def available(self) -> bool:
        return True

    def act(self, request: Any) -> Any:
        fresh = ActReply(self.inner.act(request), request.request_id)
        late = self.previous if self.previous is not None else ActReply(fresh.actions, request.request_id - 1)
        self.previous = fresh
        self.replies += 1
        return late


def test_a_lagging_actor_is_blocked_every_time_and_nothing_reaches_the_world() -> None:
    """Before: η was stamped when the reply arrived, so 25 late chunks ran and 0 were blocked."""
    v = validated(TOY)
    env = CheckedEnv(v.task)
    actor = LaggingActor(ToyExpert(8))
    loop = AgentLoop(v.compiled, env, scheduler("rule", v.compiled), actor=actor, verifier=ToyOracle(), planner=_planner(), strict=True)
    rec = Recorder()
    result = loop.run_episode(0, observers=[rec])
    stale = [b for b in rec.of(DecisionBlocked) if b.code == "chunk_stale"]
    assert actor.replies >= 3 and len(stale) == actor.replies
    assert env.actions == [] and result.env_steps == 0 and not result.success
    assert all("answers request" in b.detail for b in stale)


def test_a_reply_to_a_request_whose_context_changed_is_stale() -> None:
    """The chunk's η is the request's: an observation captured after the request was built makes it stale."""
    v = validated(TOY)
    env = CheckedEnv(v.task)

    class Recapture(ToyExpert):
        def act(self, request: Any) -> Any:  # the world is sensed again while the actor thinks
            loop_ep = loop._episode
            loop_ep.write("observation", env.observe(), producer="test")
            return super().act(request)

    loop = AgentLoop(
        v.compiled, env, scheduler("rule", v.compiled), actor=Recapture(8), verifier=ToyOracle(), planner=_planner(), strict=True
    )
    rec = Recorder()
    loop.run_episode(0, observers=[rec])
    stale = [b for b in rec.of(DecisionBlocked) if b.code == "chunk_stale"]
    assert stale and env.actions == []
    assert "'observation' changed or went stale since the request was built" in stale[0].detail


def test_blocks_inside_r_act_record_the_real_admissible_set() -> None:
    loop, _ = toy_loop(faults=[{"kind": "nan_chunk", "at_chunk": 1}])
    rec = Recorder()
    loop.run_episode(0, observers=[rec])
    block = next(b for b in rec.of(DecisionBlocked) if b.code == "chunk_nonfinite")
    decided = next(d for d in rec.of(DecisionMade) if d.step == block.step)
    assert block.admissible == decided.admissible and "run:execute_chunk" in block.admissible


def test_a_write_of_the_wrong_value_type_is_a_contract_violation() -> None:
    loop, _ = toy_loop(["loop.skills.select_subgoal.fn=scripted"])  # writes a placeholder dict as 'subgoal'
    rec = Recorder()
    loop.run_episode(0, observers=[rec])
    failure = next(f for f in rec.of(FailureRecorded) if f.source == "select_subgoal")
    assert failure.code == "contract_violation"
    assert "wrote a dict as 'subgoal', which the loop declares as type 'subgoal'" in failure.message


def test_verdicts_are_counted_by_value_type_not_by_kind_name() -> None:
    """A loop may call its verification kind anything: the stats count what holds a Verification."""
    from engine.record.stats import EpisodeStats
    from engine.record.values import summarize
    from engine.runtime.events import ArtifactWritten
    from engine.types import Verification

    stats = EpisodeStats()
    verdict = Verification("advance", True, 0, 1, "reach target")
    stats.on_event(ArtifactWritten(1, kind="judgement", value=verdict, summary=summarize(verdict)))
    stats.on_event(ArtifactWritten(2, kind="verification", value={"route": "recover"}, summary={"route": "recover"}))
    assert stats.to_dict()["verdicts"] == {"advance": 1}


def test_r_act_numbers_block_nonfinite_values_even_with_unbounded_actions() -> None:
    """The one-comparison fast path of ``R_act`` must not pass ±inf when the bounds themselves are infinite."""
    import numpy as np

    from engine.runtime.guards import check_values
    from engine.types import ActionSpec

    bounded = ActionSpec((2,), np.array([-1.0, -1.0]), np.array([1.0, 1.0]))
    unbounded = ActionSpec((2,), np.full(2, -np.inf), np.full(2, np.inf))
    ok = np.array([[0.5, -0.5]])
    assert check_values(ok, bounded) is None and check_values(ok, unbounded) is None
    for spec in (bounded, unbounded):
        for bad in (np.inf, -np.inf, np.nan):
            blocked = check_values(np.array([[0.0, bad]]), spec)
            assert blocked is not None and blocked.code.value == "chunk_nonfinite", (spec, bad)
    blocked = check_values(np.array([[1.5, 0.0]]), bounded)
    assert blocked is not None and blocked.code.value == "chunk_bounds"
    assert check_values(np.array([[1.0 + 5e-7, -1.0 - 5e-7]]), bounded) is None  # within BOUNDS_EPS


def test_every_refusal_names_its_reason_and_the_admissible_set_agrees() -> None:
    """The guards build a refusal only from what :func:`skill_unmet` / :func:`unmet` found: a missing read, a stale
    read, a spent call budget, unmet exit evidence (a predicate); the admissible set offers exactly the rest."""
    import dataclasses

    from engine.runtime.decisions import BlockCode
    from engine.runtime.episode import Episode
    from engine.runtime.guards import ADVANCE, admissible, g_advance, run_skill, skill_precondition, skill_unmet

    loop, env = toy_loop()
    compiled = loop.compiled
    ep = Episode(compiled, env, env.action_spec, lambda e: None, iter(range(1, 100)).__next__)
    state = ep.state
    ground = compiled.skills["ground_objects"]
    blocked = skill_precondition(ground, state)
    assert blocked is not None and blocked.code is BlockCode.missing_input and blocked.evidence == {"kind": "observation"}
    assert run_skill("ground_objects") not in admissible(compiled, state)
    env.reset(0)
    ep.write("observation", env.observe(), "capture_observation")
    assert skill_unmet(ground, state) is None and skill_precondition(ground, state) is None
    assert run_skill("ground_objects") in admissible(compiled, state)
    state.store.world_changed(5)  # a chunk ran: the observation no longer describes the world
    blocked = skill_precondition(ground, state)
    assert blocked is not None and blocked.code is BlockCode.stale_input and "stale" in blocked.detail
    env.reset(0)
    ep.write("observation", env.observe(), "capture_observation")
    state.store.world_changed(0)
    once = dataclasses.replace(ground, spec=ground.spec.model_copy(update={"max_calls": 1}))
    state.skill_calls["ground_objects"] = 1
    blocked = skill_precondition(once, state)
    assert blocked is not None and blocked.code is BlockCode.budget_exhausted and "1 calls" in blocked.detail
    state.phase = "preflight"  # its exit evidence is a predicate, readiness_passed, with no readiness yet
    blocked = g_advance(compiled, state)
    assert blocked is not None and blocked.code is BlockCode.exit_unmet and "readiness_passed" in blocked.detail
    assert ADVANCE not in admissible(compiled, state)
