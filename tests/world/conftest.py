"""Fixtures for the manipulation-world tests: one built env per task (reused), and episodes of the real loop."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import pytest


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


def drive(env: Any, seed: int, *, horizon: int = 16, faults: tuple[dict[str, Any], ...] = (), max_recoveries: int = 3) -> dict[str, Any]:
    """One episode of the real AgentLoop (default loop, rule scheduler, scripted expert, oracle) on ``env``.

    ``faults`` are fault specs (``engine.runtime.faults.FaultSpec`` fields). Returns success, the verdicts seen as
    ``(subgoal text, route, failure)``, the faults that fired, recoveries, env steps and the EpisodeResult.
    """
    from engine.runtime.faults import FaultSpec, with_faults
    from engine.runtime.loop import AgentLoop
    from policies.components import make_expert, make_oracle
    from policies.planners import TemplatePlanner
    from policies.schedulers import RuleScheduler
    from tests.helpers import validated

    v = validated([f"task={env.task_name}", f"actor.horizon={horizon}", f"loop.budgets.recoveries={max_recoveries}"])
    actor, world, injector = make_expert(v.params["actor"], env), env, None
    if faults:
        actor, world, injector = with_faults(actor, env, [FaultSpec(**f) for f in faults], seed)
    loop = AgentLoop(
        v.compiled,
        world,
        RuleScheduler(v.compiled),
        actor=actor,
        verifier=make_oracle(v.params["verifier"], env),
        planner=TemplatePlanner(),
        strict=True,
    )
    if injector is not None:
        injector.on_fire = loop.note_fault
    events: list[Any] = []
    result = loop.run_episode(seed, observers=[_Collect(events)])
    verdicts = [
        (e.summary["text"], e.summary["route"], e.summary["failure"]) for e in events if e.type == "artifact" and e.kind == "verification"
    ]
    fired = [e.kind for e in events if e.type == "fault"]
    return {
        "success": result.success,
        "verdicts": verdicts,
        "faults": fired,
        "recoveries": result.stats["recoveries"],
        "steps": result.env_steps,
        "result": result,
    }


class _Collect:
    """An observer keeping every event."""

    def __init__(self, events: list[Any]) -> None:
        self.events = events

    def on_event(self, ev: Any) -> None:
        self.events.append(ev)


@pytest.fixture
def driver() -> Callable[..., dict[str, Any]]:
    """The :func:`drive` helper."""
    return drive
