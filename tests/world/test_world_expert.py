"""The scripted expert: valid open-loop chunks, and every task's success is reachable."""

from __future__ import annotations

import numpy as np
import pytest

from engine.runtime.components import Actor
from engine.types import ActRequest, Subgoal
from envs.tasks import task_names
from policies.expert import ScriptedExpert

#: Stud-click stacking and the 18 cm box are beyond the pinch-grip expert; their success is shown reachable
#: by constructing the goal state instead (see below).
HARD = ("stack_2_bricks", "lift_large_box")
SOLVABLE = [n for n in task_names() if n not in HARD]


@pytest.mark.parametrize("name", SOLVABLE)
def test_expert_solves_seed_0(world_env, driver, name):
    result = driver(world_env(name), 0)
    assert result["success"], result["verdicts"][-6:]
    assert result["verdicts"][-1][1] == "finish"


@pytest.mark.parametrize(
    ("name", "seeds"), [("lift_brick", (1, 2)), ("put_box_in_zone", (1, 2)), ("stack_two_boxes", (1,)), ("cued_zone", (1, 2))]
)
def test_expert_solves_more_episodes(world_env, driver, name, seeds):
    for seed in seeds:
        assert driver(world_env(name), seed)["success"], (name, seed)


def test_stack_success_is_reachable_by_construction(world_env):
    from dm_control.manipulation import bricks

    env = world_env("stack_2_bricks")
    env.reset(0)
    assert not env.evaluate()
    physics = env.physics
    base, top = env._binding.task._bricks
    top.set_pose(physics, quaternion=base.get_pose(physics)[1])
    physics.forward()
    hole_offset = physics.bind(top.holes[0, 0]).xpos - top.get_pose(physics)[0]
    top.set_pose(physics, position=physics.bind(base.studs[0, 0]).xpos - hole_offset)
    physics.forward()
    assert bricks._min_stud_to_hole_distance(physics, base, top) < 1e-3
    assert env.evaluate()


def test_lift_large_box_success_is_reachable_by_construction(world_env):
    env = world_env("lift_large_box")
    env.reset(0)
    assert not env.evaluate()
    env.perturb("push", object="box", delta=[0.0, 0.0, 0.32])
    assert env.evaluate()


def _random_state(env, rng):
    env.reset(int(rng.integers(100)))
    for _ in range(int(rng.integers(0, 20))):
        env.step(rng.uniform(env.action_spec.minimum, env.action_spec.maximum))


@pytest.mark.parametrize("name", ["put_box_in_zone", "place_brick", "return_box", "box_in_bin"])
def test_chunks_are_bounded_finite_and_never_step_the_env(world_env, name):
    env = world_env(name)
    expert = ScriptedExpert(env)
    assert isinstance(expert, Actor) and expert.available() and expert.needs_world
    rng = np.random.default_rng(1)
    plan = tuple(Subgoal.parse(t) for t in env.plan_template)
    for subgoal in (*plan, None):
        _random_state(env, rng)
        steps, qpos = env.steps, np.array(env.physics.data.qpos)
        horizon = int(rng.integers(1, 33))
        chunk = expert.act(ActRequest(env.instruction, subgoal, {}, horizon, world=env.world(), plan=plan))
        assert chunk.shape == (horizon, 9)
        assert np.all(np.isfinite(chunk))
        assert np.all(chunk >= env.action_spec.minimum) and np.all(chunk <= env.action_spec.maximum)
        assert env.steps == steps and np.array_equal(env.physics.data.qpos, qpos)


def test_task_level_conditioning_infers_the_stage(world_env):
    env = world_env("put_box_in_zone")
    expert = ScriptedExpert(env)
    env.reset(0)
    plan = tuple(Subgoal.parse(t) for t in env.plan_template)
    while env.steps < env.max_steps and not env.evaluate():
        for action in expert.act(ActRequest(env.instruction, None, {}, 16, world=env.world(), plan=plan)):
            env.step(action)
    assert env.evaluate()
