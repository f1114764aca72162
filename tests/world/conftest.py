"""Fixtures for the manipulation-world tests: one built env per task (reused), and a small driver."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest

from engine.components import ActRequest, Subgoal, VerifyRequest


@pytest.fixture(scope="session")
def world_env() -> Iterator[Callable[[str], Any]]:
    """``world_env(name)``: the task's ManipulationEnv, built once per session."""
    from envs import make_env

    cache: dict[str, Any] = {}

    def get(name: str) -> Any:
        if name not in cache:
            cache[name] = make_env(name)
        return cache[name]

    yield get
    for env in cache.values():
        env.close()


def drive(env: Any, seed: int, *, horizon: int = 16, on_chunk: Callable[..., None] | None = None,
          max_recoveries: int = 3) -> dict[str, Any]:
    """Expert + oracle, subgoal by subgoal; ``recover`` restarts at the object's last approach.

    ``on_chunk(env, subgoal, index, chunk_count)`` runs after every chunk (fault injection).
    Returns success, the verdicts seen and the number of recoveries.
    """
    from policies.expert import ScriptedExpert
    from policies.oracle import OracleVerifier

    expert, oracle = ScriptedExpert(env), OracleVerifier(env)
    env.reset(seed)
    plan = tuple(Subgoal.parse(t) for t in env.plan_template)
    index, on_subgoal, verdicts, recoveries = 0, 0, [], 0
    while env.steps < env.max_steps:
        subgoal = plan[index]
        h = min(horizon, env.max_steps - env.steps)
        for action in expert.act(ActRequest(env.instruction, subgoal, {}, h, world=env.world(), plan=plan)):
            env.step(action)
        on_subgoal += 1
        if on_chunk is not None:
            on_chunk(env, subgoal, index, on_subgoal)
        verdict = oracle.verify(VerifyRequest(env.instruction, subgoal, {}, on_subgoal, plan, index, env.world()))
        verdicts.append((subgoal.text, verdict.route, verdict.failure))
        if verdict.route == "finish":
            break
        if verdict.route == "advance":
            index, on_subgoal = index + 1, 0
        elif verdict.route == "recover":
            recoveries += 1
            if recoveries > max_recoveries:
                break
            index, on_subgoal = restart_index(plan, index), 0
    return {"success": env.evaluate(), "verdicts": verdicts, "recoveries": recoveries, "steps": env.steps}


def restart_index(plan: tuple[Subgoal, ...], index: int) -> int:
    """Index of the last ``approach`` of the active subgoal's object (re-grasp from there)."""
    obj = plan[index].object
    return max((i for i in range(index + 1) if plan[i].object == obj and plan[i].verb == "approach"), default=index)


@pytest.fixture
def driver() -> Callable[..., dict[str, Any]]:
    """The :func:`drive` helper."""
    return drive
