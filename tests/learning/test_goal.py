"""The hand goal (``learner.waypoint``): labels stop at the subgoal's end, the controller gets the hand there from
proprioception alone, and a goal actor trains, loads and runs an episode."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest


def test_goal_labels_are_the_hand_pose_k_frames_on_and_never_cross_the_subgoal(dataset: Path) -> None:
    """Position K frames on, relative to the subgoal's object; orientation at the subgoal's end; a half turn about the
    approach axis is the same goal."""
    from learning import features as F
    from learning import goal as G
    from learning.lerobot import FEATURE_PREFIX, open_dataset
    from learning.samples import build_samples
    from learning.train import vocabulary

    ds = open_dataset(dataset)
    s = build_samples(ds, list(ds.info["embodiedskills"]["state_keys"]), vocabulary(ds))
    hand = {k: ds.column(FEATURE_PREFIX + k).astype(np.float64) for k in (G.PINCH_POS, G.PINCH_RMAT, G.FINGER_POS)}
    pos, rmat = hand[G.PINCH_POS], hand[G.PINCH_RMAT]
    segment = ds.frames.column("subgoal.segment").to_numpy()
    rows = np.arange(len(pos))
    anchor = F.anchor_offset(s.feats).astype(np.float64)
    assert (np.abs(anchor).sum(1) > 0).mean() > 0.5  # most subgoals name an object the observation reads
    labels = G.goal_labels(hand, s.segment_end, rows, 16, anchor)
    then, end = np.minimum(rows + 16, s.segment_end - 1), s.segment_end - 1
    assert (segment[then] == segment).all() and (segment[end] == segment).all() and (then < rows + 16).any()
    np.testing.assert_allclose(labels[:, 12:15], hand[G.FINGER_POS][end], atol=1e-6)
    for t in rows[:: max(1, len(rows) // 50)]:
        p, r = G.goal_pose(labels[t].astype(np.float64), pos[t], rmat[t].reshape(3, 3), anchor[t])
        np.testing.assert_allclose(p, pos[then[t]], atol=1e-5)
        np.testing.assert_allclose(r, rmat[end[t]].reshape(3, 3), atol=1e-4)
    now, zero = rmat[0].reshape(3, 3), np.zeros((1, 3))
    ends = np.array([2, 2])

    def two(second: np.ndarray) -> dict[str, np.ndarray]:
        return {
            G.PINCH_POS: np.stack([pos[0], pos[0]]),
            G.PINCH_RMAT: np.stack([now.ravel(), second.ravel()]),
            G.FINGER_POS: np.zeros((2, 3)),
        }

    same = G.goal_labels(two(now), ends, np.array([0]), 1, zero)
    half_turn = G.goal_labels(two(now @ np.diag([-1.0, -1.0, 1.0])), ends, np.array([0]), 1, zero)
    np.testing.assert_allclose(half_turn, same, atol=1e-6)
    np.testing.assert_allclose(G.goal_pose(half_turn[0].astype(np.float64), pos[0], now, zero[0])[1], now, atol=1e-5)


def test_the_anchor_survives_the_actors_normalization_round_trip() -> None:
    """The actor reads the anchor back from de-normalized float32 features: a target's presence flag of 0 comes back a
    few ulp above it (here 1.5e-8, with the flag's mean and std of a training set where 23% of the rows name a target,
    put_box_in_zone beside cued_zone), and must still read as absent, or the goal is anchored at the hand."""
    from learning import features as F

    obs = {
        "jaco_arm/jaco_hand/pinch_site_pos": np.array([[0.008, -0.047, 0.283]]),
        "red_box/position": np.array([[-0.134, -0.004, 0.022]]),
        "red_box/orientation": np.array([[1.0, 0.0, 0.0, 0.0]]),
    }
    raw = F.encode(obs, [], "red_box", None, np.zeros(1), np.zeros(1))
    flag = raw.shape[1] - F.SLOT - F.EXTRA + 14  # the target slot's presence flag
    mean, std = np.zeros(raw.shape[1], np.float32), np.ones(raw.shape[1], np.float32)
    mean[flag], std[flag] = 0.22731675, 0.419084
    back = ((raw - mean) / std).astype(np.float32) * std + mean
    assert 0 < back[0, flag] < 1e-6
    np.testing.assert_allclose(
        F.anchor_offset(back)[0], obs["red_box/position"][0] - obs["jaco_arm/jaco_hand/pinch_site_pos"][0], atol=1e-6
    )


def test_an_object_frame_goal_is_where_the_held_object_goes_whatever_the_grip() -> None:
    """``learner.goal_frame=object``: on ``carry box to zone`` the label is the held object's position K frames on
    relative to the target, one label for two grips a centimetre apart that carry the box along one path, and the
    deployed goal puts the hand where each grip needs it; a subgoal without a target keeps the pinch frame."""
    from learning import features as F
    from learning import goal as G

    steps = np.linspace(0.0, 1.0, 20)[:, None]
    box = np.array([-0.10, 0.0, 0.13]) + steps * np.array([0.20, 0.05, -0.05])  # where the box is carried
    zone = np.array([0.12, 0.06, 0.0])
    rmat = np.tile(np.eye(3).ravel(), (len(box), 1))
    rows, ends = np.arange(len(box) - 4), np.full(len(box), len(box))
    by_grip = []
    for grip in (np.array([0.0, 0.0, -0.02]), np.array([0.01, 0.0, -0.02])):  # where the box sits below the pinch site
        pinch = box - grip
        hand = {G.PINCH_POS: pinch, G.PINCH_RMAT: rmat, G.FINGER_POS: np.zeros((len(box), 3))}
        obs = {
            G.PINCH_POS: pinch,
            "box/position": box,
            "box/orientation": np.tile([1.0, 0.0, 0.0, 0.0], (len(box), 1)),
            "zone/center": np.tile(zone, (len(box), 1)),
            "zone/half": np.full((len(box), 3), 0.03),
        }
        feats = F.encode(obs, [], "box", "zone", np.zeros(len(box)), np.zeros(len(box)))
        anchor = F.anchor_offset(feats, "object").astype(np.float64)
        np.testing.assert_allclose(F.anchor_offset(feats), zone - pinch, atol=1e-6)  # the pinch frame: the target
        labels = G.goal_labels(hand, ends, rows, 4, anchor[rows])
        np.testing.assert_allclose(labels[:, :3], box[rows + 4] - zone, atol=1e-6)  # where the box goes, from the zone
        by_grip.append(labels)
        for t in rows:  # deployed: the goal pose is the hand's pose that puts this box there with this grip
            p, _ = G.goal_pose(labels[t].astype(np.float64), pinch[t], np.eye(3), anchor[t])
            np.testing.assert_allclose(p, pinch[t + 4], atol=1e-6)
    np.testing.assert_allclose(by_grip[0][:, :3], by_grip[1][:, :3], atol=1e-6)  # one label for either grip
    only_object = F.encode({G.PINCH_POS: box[:1] + 0.02, "box/position": box[:1]}, [], "box", None, np.zeros(1), np.zeros(1))
    np.testing.assert_allclose(F.anchor_offset(only_object, "object"), F.anchor_offset(only_object), atol=1e-9)
    from engine import ConfigError

    assert G.goal_frame({}) == "pinch" and G.goal_frame({"goal_frame": "object"}) == "object"
    with pytest.raises(ConfigError, match="learner.goal_frame"):
        G.goal_frame({"goal_frame": "box"})


def test_the_controller_takes_the_hand_to_its_goal_reading_proprioception_only() -> None:
    from envs import make_env
    from learning.goal import GoalController

    env = make_env("lift_brick")
    try:
        env.reset(3)
        controller = GoalController(env.robot_model())
        obs = env.observe().data
        start = np.asarray(obs["jaco_arm/jaco_hand/pinch_site_pos"], dtype=np.float64)
        rmat = np.asarray(obs["jaco_arm/jaco_hand/pinch_site_rmat"], dtype=np.float64).reshape(3, 3)
        x = rmat[:, 0]
        fingers = np.asarray(obs["jaco_arm/jaco_hand/joints_pos"], dtype=np.float64) + 0.3
        goal = np.r_[0.06, -0.04, -0.05, rmat[:, 2], np.outer(x, x)[np.triu_indices(3)], fingers]  # 8.8 cm away, same orientation
        for _ in range(2):
            obs = env.observe().data
            chunk = controller.arm_chunk(obs, goal, start - np.asarray(obs["jaco_arm/jaco_hand/pinch_site_pos"]), 16)
            fingers_chunk = controller.finger_chunk(obs, goal, 16)
            assert chunk.shape == (16, 6) and fingers_chunk.shape == (16, 3) and np.isfinite(chunk).all()
            for a, f in zip(chunk, fingers_chunk):
                env.step(np.r_[a, f])
        reached = np.asarray(env.observe().data["jaco_arm/jaco_hand/pinch_site_pos"]) - start
        assert np.linalg.norm(reached - goal[:3]) < 0.01, reached
        np.testing.assert_allclose(env.observe().data["jaco_arm/jaco_hand/joints_pos"], fingers, atol=0.05)
    finally:
        env.close()


def test_a_goal_actor_trains_loads_and_runs_an_episode(dataset: Path, tmp_path: Path, tiny: dict[str, Any], collect_run: Any) -> None:
    from engine import ConfigError
    from learning.actor import LearnedActor
    from learning.goal import GOAL_VERBS, VERSION
    from learning.train import train

    metrics = train({**tiny, "steps": 6, "waypoint": 16}, str(dataset), tmp_path / "t", progress=False, log=lambda m: None)
    assert np.isfinite(metrics["eval_loss"])
    ckpt = tmp_path / "t" / "checkpoint"
    assert json.loads((ckpt / "config.json").read_text())["waypoint"] == 16
    with pytest.raises(ConfigError, match="kinematic model"):
        LearnedActor.load(ckpt)  # no env: nothing to drive the arm with
    config = json.loads((ckpt / "config.json").read_text())
    assert config["goal_version"] == VERSION and config["goal_frame"] == "pinch"
    older = tmp_path / "older"
    shutil.copytree(ckpt, older)
    (older / "config.json").write_text(json.dumps({**config, "goal_version": 1}))
    with pytest.raises(ConfigError, match="goal_version: 1, this code reads hand goals of version"):
        LearnedActor.load(older)  # its goals were labelled with another anchor: refused, not misread
    from types import SimpleNamespace

    from engine.types import Subgoal
    from envs import make_env

    env = make_env("lift_brick")
    try:
        never = LearnedActor.load(ckpt, env=env, goal_verbs={})  # {}: the chunk everywhere
    finally:
        env.close()
    assert never.goal_parts(SimpleNamespace(subgoal=Subgoal.parse("approach brick"))) == ()
    seen: list[Any] = []
    original = LearnedActor.act

    def spy(self: Any, request: Any) -> Any:
        chunk = original(self, request)
        seen.append((request.subgoal.verb, self.goal_parts(request), chunk))
        return chunk

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(LearnedActor, "act", spy)
        collect_run(tmp_path / "r", ["task=lift_brick", "run.episodes=1", "seed=100001", "actor=learned", f"actor.checkpoint={ckpt}"])
    want = GOAL_VERBS  # actor.goal_verbs null
    assert seen and all(parts == want.get(verb, ()) and chunk.shape == (16, 9) for verb, parts, chunk in seen)
    assert {verb for verb, _, _ in seen} & set(want)
