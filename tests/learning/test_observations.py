"""What a policy may legitimately read: sensors read now, region poses, names bound to sensor keys, no poses with vision."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def test_observe_reads_the_physics_now_not_the_last_step() -> None:
    """A push applied between two steps shows in the very next observation."""
    from envs import make_env

    env = make_env("lift_brick")
    try:
        env.reset(0)
        env.step(np.zeros(9))
        before = env.observe().data["brick/position"]
        assert env.perturb("push", object="brick", delta=[0.05, 0.0, 0.0])
        after = env.observe().data["brick/position"]
        assert after[0] - before[0] > 0.04
    finally:
        env.close()


def test_observations_carry_region_poses_and_vision_ones_no_poses() -> None:
    from envs import make_env

    feats = make_env("put_box_in_zone")
    vis = make_env("put_box_in_zone", vision=True, image_size=64)
    try:
        feats.reset(1)
        obs = feats.observe().data
        region = feats.world().regions["green_zone"]
        np.testing.assert_allclose(obs["green_zone/center"], region.center)
        np.testing.assert_allclose(obs["green_zone/half"], region.half)
        assert "red_box/position" in obs
        vis.reset(1)
        vobs = vis.observe().data
        assert vobs["front_close"].shape == (64, 64, 3) and vobs["front_close"].dtype == np.uint8
        pose_like = [k for k in vobs if k.startswith(("red_box/", "green_zone/"))]
        assert pose_like == []  # no object or region pose: the policy must find them in pixels
        assert set(vobs) - {"front_close"} == {k for k in obs if k.startswith("jaco_arm/")}  # proprioception only
    finally:
        feats.close()
        vis.close()


def test_grounding_binds_plan_names_to_sensor_keys(collected: Path) -> None:
    """The plan says ``brick``; dm_control keys the prop ``duplo2x4/``: grounding and world_state now see the brick."""
    from engine import read_trace
    from engine.runtime.events import ArtifactWritten

    trace = read_trace(collected / "traces" / "episode_0000.jsonl")
    values = {e.kind: trace.value(e) for e in trace.of_type(ArtifactWritten) if e.kind in ("grounding", "world_state")}
    assert values["grounding"]["brick"]["kind"] == "prop"
    assert "brick/position" in values["grounding"]["brick"]["sensors"]
    assert set(values["world_state"]["entities"]["brick"]) >= {"position", "orientation"}
