"""The dm_control env adapter: every task builds, resets deterministically, steps, observes, evaluates."""

from __future__ import annotations

import numpy as np
import pytest

from engine.errors import InfraFailure
from engine.runtime.components import EnvAdapter
from envs.task_spec import task_entities
from envs.tasks import load_task, task_names

TASKS = task_names()
AUTHORED = [n for n in TASKS if load_task(n).scene is not None]


def _poses(env):
    return {n: np.array(b.pos) for n, b in env.world().objects.items()}, np.array(env.world().pinch_pos)


@pytest.mark.parametrize("name", TASKS)
def test_builds_resets_steps_and_evaluates(world_env, name):
    env = world_env(name)
    assert isinstance(env, EnvAdapter)
    env.reset(0)
    assert env.steps == 0 and env.action_spec.shape == (9,)
    assert np.all(env.action_spec.minimum < 0) and np.all(env.action_spec.maximum > 0)
    obs = env.observe().data
    assert obs and all(np.all(np.isfinite(v)) for v in obs.values())
    rng = np.random.default_rng(0)
    for _ in range(5):
        env.step(rng.uniform(env.action_spec.minimum, env.action_spec.maximum))
    assert env.steps == 5
    assert isinstance(env.evaluate(), bool)
    assert dict(env.entities()) == task_entities(load_task(name))
    world = env.world()
    assert set(world.objects) | set(world.regions) >= {n for n, k in env.entities().items() if k != "alias"}


@pytest.mark.parametrize("name", ["lift_brick", "put_box_in_zone", "stack_three_boxes"])
def test_reset_is_deterministic_per_seed_and_reuses_the_model(world_env, name):
    env = world_env(name)
    env.reset(3)
    model = env.physics.model.ptr
    first = _poses(env)
    for _ in range(10):
        env.step(np.full(9, 0.3))
    env.reset(3)
    again = _poses(env)
    env.reset(4)
    other = _poses(env)
    assert env.physics.model.ptr is model
    assert all(np.allclose(first[0][k], again[0][k]) for k in first[0]) and np.allclose(first[1], again[1])
    assert not np.allclose(first[1], other[1])


@pytest.mark.parametrize("name", AUTHORED)
def test_authored_tasks_are_not_solved_at_reset(world_env, name):
    env = world_env(name)
    for seed in range(3):
        env.reset(seed)
        assert not env.evaluate(), (name, seed)


def test_vision_adds_camera_images():
    from envs import make_env

    env = make_env("put_box_in_zone", vision=True, image_size=64)
    env.reset(0)
    image = env.observe().data["front_close"]
    assert image.dtype == np.uint8 and image.shape == (64, 64, 3)
    assert image.std() > 5  # a rendered scene, not a blank frame
    env.close()


def test_a_second_camera_is_added_to_the_arena_and_rendered():
    """``env.cameras`` may name any of dm_control manipulation's arena cameras; a task that lacks one gets it."""
    from typing import get_args

    from envs import make_env
    from envs.registration import DmControlParams
    from envs.render import CAMERAS

    assert set(get_args(DmControlParams.model_fields["cameras"].annotation.__args__[0])) == set(CAMERAS)  # one list
    env = make_env("reach_site", vision=True, image_size=64, cameras=("front_close", "left_close"))
    env.reset(0)
    data = env.observe().data
    front, left = data["front_close"], data["left_close"]
    assert front.shape == left.shape == (64, 64, 3) and left.std() > 5
    assert np.abs(front.astype(int) - left.astype(int)).mean() > 10  # another view, not a copy
    env.close()


@pytest.mark.parametrize("mode", ["velocity", "nan"])
def test_physics_blowup_is_an_infra_failure(world_env, mode):
    env = world_env("lift_brick")
    env.reset(0)
    env.perturb("diverge", mode=mode)
    with pytest.raises(InfraFailure) as info:
        env.step(np.zeros(9))
    assert info.value.code == "physics_diverged"
    with pytest.raises(InfraFailure):
        env.step(np.zeros(9))
    env.reset(0)
    env.step(np.zeros(9))
    assert env.steps == 1


def test_push_moves_an_object(world_env):
    env = world_env("put_box_in_zone")
    env.reset(0)
    before = env.world().objects["red_box"].pos
    assert env.perturb("push", object="red_box", delta=[0.05, 0.0, 0.0])
    assert np.allclose(env.world().objects["red_box"].pos - before, [0.05, 0.0, 0.0], atol=1e-6)
    with pytest.raises(ValueError, match="unknown perturbation"):
        env.perturb("shake")


def test_cue_is_shown_only_at_the_start_and_names_a_zone(world_env):
    env = world_env("cued_zone")
    picked = set()
    for seed in range(6):
        env.reset(seed)
        world = env.world()
        zone = world.aliases["cued_zone"]
        picked.add(zone)
        colour = np.array(load_task("cued_zone").scene.regions[zone].rgba[:3])
        assert np.allclose(env.observe().data["cue/rgb"], colour)
        for _ in range(9):
            env.step(np.zeros(9))
        assert np.allclose(env.observe().data["cue/rgb"], 0.0)
    assert picked == {"red_zone", "blue_zone"}


def test_start_place_is_remembered_after_the_box_moves(world_env):
    env = world_env("return_box")
    env.reset(2)
    start = env.world().objects["box"].pos
    env.perturb("push", object="box", delta=[0.1, 0.1, 0.0])
    world = env.world()
    assert np.allclose(world.regions["box_start"].center, start)
    assert not world.regions["box_start"].contains(world.objects["box"].pos)
