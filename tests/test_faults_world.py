"""Every fault type on real dm_control physics: bad chunks never reach MuJoCo, stale readings never drive
an action, perturbations are met by verify/recover, a broken simulator ends as an infrastructure failure."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from engine.app.runner import build_loop
from engine.runtime.events import ArtifactWritten, ChunkExecuted, DecisionBlocked
from tests.helpers import validated


def episode(task: str, fault: str, seed: int = 0) -> tuple[Any, list[Any], list[np.ndarray]]:
    """One episode with ``fault``; returns the result, the events, and every action MuJoCo received."""
    loop, c = build_loop(validated([f"task={task}", f"faults=[{fault}]"]))
    reached: list[np.ndarray] = []
    step = c.env.step

    def recording_step(action: np.ndarray) -> None:
        reached.append(np.array(action))
        step(action)

    c.env.step = recording_step
    events: list[Any] = []

    class Keep:
        def on_event(self, ev: Any) -> None:
            events.append(ev)

    try:
        result = loop.run_episode(seed, observers=[Keep()])
    finally:
        c.env.close()
    return result, events, reached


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
def test_bad_chunks_are_rejected_before_mujoco_sees_them(kind: str, code: str) -> None:
    result, events, reached = episode("lift_brick", f"{{kind: {kind}, at_chunk: 3}}")
    assert [e.code for e in events if isinstance(e, DecisionBlocked)] == [code]
    bounds = 5.0 + 1e-6  # the largest |action| the Jaco accepts (finger velocities)
    assert reached and all(a.shape == (9,) and np.isfinite(a).all() and np.abs(a).max() <= bounds for a in reached)
    assert result.success, "recovery retried the subgoal with a good chunk"


def test_stale_readings_never_drive_an_action() -> None:
    result, events, _ = episode("lift_brick", "{kind: stale_observation, times: 4}")
    assert result.stats["faults"] == {"stale_observation": 4} and result.success
    captured_at = None
    for ev in events:
        if isinstance(ev, ArtifactWritten) and ev.kind == "observation":
            captured_at = ev.value.step
        if isinstance(ev, ChunkExecuted):
            assert captured_at == ev.env_steps - ev.executed, "a chunk started from an observation older than the world"


def test_a_push_during_approach_is_absorbed() -> None:
    result, _, _ = episode("put_box_in_zone", "{kind: push, on_verb: approach, params: {object: red_box, delta: [0.06, 0.04, 0.0]}}")
    assert result.stats["faults"] == {"push": 1} and result.success


def test_a_broken_simulator_is_an_infrastructure_failure_not_a_crash() -> None:
    result, events, _ = episode("lift_brick", "{kind: diverge, at_chunk: 2}")
    assert result.stats["infra_by_code"] == {"physics_diverged": 1} and result.stats["agent_failures"] == 0
    assert result.reason == "abort" and not result.success
    assert events[-1].type == "end"


def test_a_divergence_between_steps_is_seen_by_the_next_observation_and_caught_by_preflight() -> None:
    """Before, observe() returned the last step's cached reading: 1e9 rad/s joints were observed at 0.009."""
    import numpy as np

    from envs import make_env
    from skills.preflight import diverged

    env = make_env("lift_brick")
    try:
        env.reset(0)
        env.step(np.zeros(9))
        assert diverged(env.observe(), 100.0) == {}
        env.perturb("diverge")
        obs = env.observe()
        assert np.abs(obs.data["jaco_arm/joints_vel"]).max() > 1e8
        assert diverged(obs, 100.0)["jaco_arm/joints_vel"] > 1e8
    finally:
        env.close()
