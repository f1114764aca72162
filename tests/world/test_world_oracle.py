"""The oracle verifier: routes from physics, failure codes, and recovery by re-grasping."""

from __future__ import annotations

import numpy as np
import pytest

from engine.runtime.components import Verifier
from engine.types import ActRequest, Subgoal, Verdict, VerifyRequest
from policies.expert import ScriptedExpert
from policies.oracle import FAILURES, OracleVerifier


def _run(env, expert, plan, index, chunks=1):
    for _ in range(chunks):
        request = ActRequest(env.instruction, plan[index], {}, 16, world=env.world(), plan=plan)
        for action in expert.act(request):
            env.step(action)


def _verify(oracle, env, plan, index, chunks=1) -> Verdict:
    return oracle.verify(VerifyRequest(env.instruction, plan[index], {}, chunks, plan, index, env.world()))


def _advance_to(env, expert, oracle, plan, verb):
    """Run subgoals until ``verb`` is the active one; return its index."""
    index = 0
    while plan[index].verb != verb:
        for n in range(1, 13):
            _run(env, expert, plan, index)
            if _verify(oracle, env, plan, index, n).route == "advance":
                break
        else:
            pytest.fail(f"{plan[index].text} did not complete")
        index += 1
    return index


@pytest.mark.parametrize("name", ["put_box_in_zone", "return_box", "cued_zone"])
def test_drop_during_carry_is_detected_and_regrasping_recovers(world_env, driver, name):
    env = world_env(name)
    result = driver(env, 0, faults=({"kind": "drop_held", "on_verb": "carry"},))
    assert result["faults"] == ["drop_held"]
    failures = [v for v in result["verdicts"] if v[1] == "recover"]
    assert failures[0] == (next(t for t in env.plan_template if t.startswith("carry")), "recover", "object_dropped")
    texts = [v[0] for v in result["verdicts"]]
    after = texts[texts.index(failures[0][0]) + 1 :]
    assert after[0].startswith("approach") and any(t.startswith("grasp") for t in after)
    assert result["success"] and result["recoveries"] == 1


def test_verdicts_through_an_episode(world_env):
    env = world_env("lift_brick")
    expert, oracle = ScriptedExpert(env), OracleVerifier(env)
    assert isinstance(oracle, Verifier) and oracle.needs_world
    env.reset(0)
    plan = tuple(Subgoal.parse(t) for t in env.plan_template)
    assert _verify(oracle, env, plan, 0).route == "continue"
    index = _advance_to(env, expert, oracle, plan, "lift")
    routes = []
    for n in range(1, 8):
        _run(env, expert, plan, index)
        verdict = _verify(oracle, env, plan, index, n)
        routes.append(verdict.route)
        if verdict.done:
            break
    assert routes[-1] == "finish" and set(routes[:-1]) <= {"continue"}
    assert verdict.evidence["held"] == "brick"


def test_empty_grasp_is_a_grasp_failure(world_env):
    env = world_env("lift_brick")
    oracle = OracleVerifier(env)
    env.reset(0)
    plan = tuple(Subgoal.parse(t) for t in env.plan_template)
    for _ in range(40):  # close the hand in the air
        env.step(np.array([0, 0, 0, 0, 0, 0, 5.0, 5.0, 5.0]))
    verdict = _verify(oracle, env, plan, 2)
    assert (verdict.route, verdict.failure) == ("recover", "grasp_failed")


def test_release_away_from_the_target_is_misplaced(world_env):
    env = world_env("put_box_in_zone")
    expert, oracle = ScriptedExpert(env), OracleVerifier(env)
    env.reset(0)
    plan = tuple(Subgoal.parse(t) for t in env.plan_template)
    index = _advance_to(env, expert, oracle, plan, "carry")
    release = next(i for i, s in enumerate(plan) if s.verb == "release")
    for n in range(1, 5):  # let go before carrying: the box lands beside its start, not in the zone
        _run(env, expert, plan, release)
        verdict = _verify(oracle, env, plan, release, n)
        if verdict.route != "continue":
            break
    assert index < release
    assert (verdict.route, verdict.failure) == ("recover", "misplaced")
    assert verdict.failure in FAILURES


def test_no_progress_after_the_chunk_budget(world_env):
    env = world_env("put_box_in_zone")
    oracle = OracleVerifier(env, max_chunks=3)
    env.reset(0)
    plan = tuple(Subgoal.parse(t) for t in env.plan_template)
    assert _verify(oracle, env, plan, 0, chunks=2).route == "continue"
    verdict = _verify(oracle, env, plan, 0, chunks=3)
    assert (verdict.route, verdict.failure) == ("recover", "no_progress")
