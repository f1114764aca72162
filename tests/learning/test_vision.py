"""The vision actor: no object pose in its requests or inputs, camera dataset → train a few steps → load →
an episode with ``actor=learned``; poses are refused wherever they could slip in."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

#: 64x64 images and a 48x48 crop: small enough for a test, the same code as the 128/96 benchmark.
VISION_ENV = ["env.vision=true", "env.image_size=64"]
TINY_VISION = {
    "name": "actor",
    "kind": "vision",
    "lr": 1e-3,
    "weight_decay": 1e-4,
    "chunk": 16,
    "eval_fraction": 0.5,
    "threads": 1,
    "successes_only": False,
    "tasks": None,
    "episodes_per_task": None,
    "resume": True,
    "steps": 6,
    "batch_size": 16,
    "cameras": None,
    "crop": [16, 8, 48, 48],
    "shift": 2,
    "channels": 16,
    "keypoints": 8,
    "hidden": 32,
    "text_dim": 16,
    "aux_weight": 1.0,
    "eval_every": 3,
    "checkpoint_every": 3,
    "eval_rows": 64,
}
PROPRIO = ("jaco_arm/",)


@pytest.fixture(scope="module")
def vision_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two recorded expert episodes of lift_brick with camera images (seeds 0, 1)."""
    from engine import compose, validate_config
    from learning.collect import collect

    out = tmp_path_factory.mktemp("vcollect") / "run"
    resolved = compose(["task=lift_brick", "run.episodes=2", "seed=0", *VISION_ENV])
    collect(validate_config(resolved), resolved, out, log=lambda m: None)
    return out


@pytest.fixture(scope="module")
def vision_dataset(vision_run: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from learning.build import build

    out = tmp_path_factory.mktemp("vds") / "lift"
    build([str(vision_run)], out, progress=False, log=lambda m: None)
    return out


@pytest.fixture(scope="module")
def vision_trained(vision_dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    from learning.train import train

    out = tmp_path_factory.mktemp("vtrain") / "run"
    train(dict(TINY_VISION), str(vision_dataset), out, seed=0, progress=False, log=lambda m: None)
    return out


def test_a_vision_request_carries_no_pose_and_true_poses_are_only_training_targets(vision_run: Path, vision_dataset: Path) -> None:
    from learning.record import load_recording

    meta, arrays = load_recording(vision_run / "recordings" / "episode_0000.npz")
    request_keys = {k[len("request/obs/") :] for k in arrays if k.startswith("request/obs/")}
    assert "front_close" in request_keys
    assert {k for k in request_keys if k != "front_close" and not k.startswith(PROPRIO)} == set()  # no brick/…, no zone
    assert all(set(r["entities"].get("brick", ())) & request_keys == set() for r in meta["requests"])
    priv = arrays["frame/privileged/brick/position"]
    assert priv.shape == (len(arrays["frame/action"]), 3) and np.ptp(priv[:, 2]) > 0.1  # the brick was lifted
    info = json.loads((vision_dataset / "meta" / "info.json").read_text())
    assert not [k for k in info["features"] if k.startswith("observation.") and "brick" in k]
    assert info["features"]["privileged.brick/position"]["shape"] == [3]
    assert info["features"]["observation.images.front_close"]["shape"] == [64, 64, 3]


def test_auxiliary_targets_are_the_subgoal_objects_true_pose(vision_dataset: Path) -> None:
    from learning.lerobot import open_dataset
    from learning.vision_train import aux_of

    ds = open_dataset(vision_dataset)
    aux, mask = aux_of(ds)
    assert mask[:, 0].all() and not mask[:, 1].any()  # every lift_brick subgoal names the brick, none a target
    np.testing.assert_allclose(aux[:, :3], ds.column("privileged.brick/position"), atol=1e-6)
    lift = np.array([ds.tasks[i] == "lift brick" for i in ds.frames.column("task_index").to_numpy()])
    rel = aux[lift, :3] - ds.column("observation.features.jaco_arm/jaco_hand/pinch_site_pos")[lift]
    assert np.linalg.norm(rel[:, :2], axis=1).max() < 0.05 and np.ptp(aux[lift, 2]) > 0.1  # lifted, held in the pinch
    np.testing.assert_allclose(aux[:, 3] ** 2 + aux[:, 4] ** 2, 1.0, atol=1e-5)


def test_a_regions_centre_is_a_training_target_and_never_an_input(tmp_path: Path) -> None:
    """reach_site's target is a region (no sensor, no body): its centre is recorded per frame as the perception's
    target for `reach target`, and no request or dataset observation carries it."""
    from engine import compose, validate_config
    from learning.build import build
    from learning.collect import collect
    from learning.lerobot import open_dataset
    from learning.record import load_recording
    from learning.vision_train import aux_of

    resolved = compose(["task=reach_site", "run.episodes=1", "seed=3", *VISION_ENV])
    collect(validate_config(resolved), resolved, tmp_path / "run", log=lambda m: None)
    _, arrays = load_recording(tmp_path / "run" / "recordings" / "episode_0000.npz")
    assert not [k for k in arrays if k.startswith(("request/obs/target", "frame/obs/target"))]
    centre = arrays["frame/privileged/target/position"]
    assert np.ptp(centre, axis=0).max() == 0 and np.abs(centre[0]).max() > 0  # the region's fixed centre, every frame
    np.testing.assert_array_equal(arrays["frame/privileged/target/yaw"], 0.0)
    build([str(tmp_path / "run")], tmp_path / "ds", progress=False, log=lambda m: None)
    ds = open_dataset(tmp_path / "ds")
    assert not [k for k in ds.info["features"] if k.startswith("observation.features.target")]
    aux, mask = aux_of(ds)
    assert mask[:, 0].all() and set(ds.tasks) == {"reach target"}
    np.testing.assert_allclose(aux[:, :3], centre, atol=1e-6)


def test_vision_actor_trains_loads_and_runs_an_episode_without_poses(
    vision_trained: Path, tmp_path: Path, collect_run: Any, monkeypatch: pytest.MonkeyPatch, run_esk: Any
) -> None:
    from learning.actor import LearnedActor
    from learning.vision_actor import VisionActor

    cfg = json.loads((vision_trained / "checkpoint" / "config.json").read_text())
    assert cfg["kind"] == "vision" and cfg["step"] == 6 and cfg["cameras"] == ["front_close"] and cfg["crop"] == [16, 8, 48, 48]
    metrics = json.loads((vision_trained / "metrics.json").read_text())
    assert np.isfinite(metrics["eval_loss"]) and metrics["eval_aux_xy_mm_median"] > 0
    assert isinstance(LearnedActor.load(vision_trained / "checkpoint"), VisionActor)
    seen: list[Any] = []
    original = VisionActor.inputs

    def spy(self: Any, request: Any) -> Any:
        seen.append(request)
        return original(self, request)

    monkeypatch.setattr(VisionActor, "inputs", spy)
    ckpt = f"actor.checkpoint={vision_trained / 'checkpoint'}"
    collect_run(tmp_path / "r", ["task=lift_brick", "run.episodes=1", "seed=100000", "actor=learned", ckpt, *VISION_ENV])
    assert seen and all(r.world is None for r in seen)
    for r in seen:
        assert {k for k in r.observation if not k.startswith(PROPRIO)} == {"front_close"}
    # the same checkpoint through the CLI, the unchanged loop
    proc = run_esk("run", "actor=learned", ckpt, *VISION_ENV, "run.episodes=1", "seed=100001", f"hydra.run.dir={tmp_path / 'cli'}")
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "cli" / "summary.json").read_text())
    assert summary["actor"] == "learned" and summary["episodes"][0]["chunks"] >= 1


def test_vision_policy_reads_the_perceptions_estimate_and_runs_without_poses(
    vision_trained: Path, vision_dataset: Path, tmp_path: Path, collect_run: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """learner=vision_policy: the vision actor's pose estimate in a features head's object slot, one checkpoint."""
    import shutil

    from engine import ConfigError
    from learning import vision_policy as VP
    from learning.actor import LearnedActor
    from learning.train import train

    learner = {
        **TINY_VISION,
        "kind": "vision_policy",
        "hidden": 32,
        "layers": 2,
        "pose_noise": 0.003,
        "yaw_noise": 0.05,
        "noise_copies": 2,
        "outlier_fraction": 0.5,
        "outlier_noise": 0.03,
    }
    with pytest.raises(ConfigError, match="learner.perception"):
        train({**learner, "perception": None}, str(vision_dataset), tmp_path / "none", progress=False, log=lambda m: None)
    perception = tmp_path / "perception"
    shutil.copytree(vision_trained / "checkpoint", perception)
    out = tmp_path / "policy"
    train({**learner, "perception": str(perception)}, str(vision_dataset), out, seed=0, progress=False, log=lambda m: None)
    cfg = json.loads((out / "checkpoint" / "config.json").read_text())
    assert cfg["kind"] == "vision_policy" and cfg["perception"]["kind"] == "vision" and cfg["perception_xy_mm_median"] > 0
    shutil.rmtree(perception)  # the checkpoint carries the perception's weights
    actor = LearnedActor.load(out / "checkpoint")
    assert isinstance(actor, VP.VisionPolicyActor) and actor.needs_world is False
    from engine.types import ActRequest, Plan

    plan = Plan.from_texts(["approach brick", "lift brick"])
    obs = {k: np.zeros(1) for k in actor.state_keys} | {"front_close": np.zeros((64, 64, 3), np.uint8), "brick/position": np.zeros(3)}
    with pytest.raises(ConfigError, match=r"brick/position.*must not see object poses"):
        actor.act(ActRequest("lift the brick", plan.subgoals[0], obs, 16, plan=plan.subgoals, task="lift_brick"))
    estimates: list[Any] = []
    original = VP.Perception.estimate

    def spy(self: Any, images: Any, *args: Any) -> Any:
        estimates.append(original(self, images, *args))
        return estimates[-1]

    monkeypatch.setattr(VP.Perception, "estimate", spy)
    seen: list[Any] = []
    act = VP.VisionPolicyActor.act
    monkeypatch.setattr(VP.VisionPolicyActor, "act", lambda self, request: seen.append(dict(request.observation)) or act(self, request))
    collect_run(
        tmp_path / "r",
        ["task=lift_brick", "run.episodes=1", "seed=100000", "actor=learned", f"actor.checkpoint={out / 'checkpoint'}", *VISION_ENV],
    )
    assert estimates and len(estimates) == len(seen)
    assert all(pos.shape == (1, 3) and np.isfinite(pos).all() and target is None for pos, _, target in estimates)
    assert all({k for k in obs if not k.startswith(PROPRIO)} == {"front_close"} for obs in seen)


def test_a_vision_policy_with_a_hand_goal_drives_the_arm_there(
    vision_trained: Path, vision_dataset: Path, tmp_path: Path, collect_run: Any
) -> None:
    """learner.waypoint on the vision policy: the head also predicts where the hand should go, relative to the
    perception's estimate, and on the goal verbs the arm follows it through the controller, as the features actor's."""
    from engine import ConfigError
    from learning import goal as G
    from learning import vision_policy as VP
    from learning.actor import LearnedActor
    from learning.train import train

    policy = {**POLICY, "waypoint": 16, "goal_frame": "object", "perception": str(vision_trained / "checkpoint")}
    train(policy, str(vision_dataset), tmp_path / "p", progress=False, log=lambda m: None)
    ckpt = tmp_path / "p" / "checkpoint"
    cfg = json.loads((ckpt / "config.json").read_text())
    assert cfg["kind"] == "vision_policy" and cfg["waypoint"] == 16 and cfg["goal_version"] == G.VERSION
    assert cfg["goal_frame"] == "object"  # what the deployed actor anchors its goals with
    with pytest.raises(ConfigError, match="kinematic model"):
        LearnedActor.load(ckpt)  # no env: nothing to drive the arm with
    arm: list[np.ndarray] = []
    plan_arm = G.GoalController.arm_chunk
    seen: list[Any] = []
    act = VP.VisionPolicyActor.act

    def spy(self: Any, request: Any) -> Any:
        n = len(arm)
        chunk = act(self, request)
        seen.append((request.subgoal.verb, self.goal_parts(request), chunk, arm[n:], request.action_spec))
        return chunk

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(G.GoalController, "arm_chunk", lambda self, *a: arm.append(plan_arm(self, *a)) or arm[-1])
        mp.setattr(VP.VisionPolicyActor, "act", spy)
        collect_run(
            tmp_path / "r", ["task=lift_brick", "run.episodes=1", "seed=100000", "actor=learned", f"actor.checkpoint={ckpt}", *VISION_ENV]
        )
    assert seen and {verb for verb, *_ in seen} & set(G.GOAL_VERBS)
    for verb, parts, chunk, planned, spec in seen:
        assert parts == G.GOAL_VERBS.get(verb, ()) and chunk.shape == (16, 9)
        assert len(planned) == ("arm" in parts)
        if planned:  # the arm's commands are the controller's, clipped to the action bounds
            np.testing.assert_allclose(chunk[:, :6], np.clip(planned[0], spec.minimum[:6], spec.maximum[:6]))


def _camera_dataset(tmp_path_factory: pytest.TempPathFactory, task: str) -> Path:
    """Two expert episodes of ``task`` with camera images (seeds 0, 1), built into a dataset."""
    from engine import compose, validate_config
    from learning.build import build
    from learning.collect import collect

    out = tmp_path_factory.mktemp(task)
    resolved = compose([f"task={task}", "run.episodes=2", "seed=0", *VISION_ENV])
    collect(validate_config(resolved), resolved, out / "run", log=lambda m: None)
    build([str(out / "run")], out / "ds", progress=False, log=lambda m: None)
    return out / "ds"


@pytest.fixture(scope="module")
def zone_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two put_box_in_zone episodes with camera images (seeds 0, 1): subgoals with an object and a target."""
    return _camera_dataset(tmp_path_factory, "put_box_in_zone")


POLICY = {**TINY_VISION, "kind": "vision_policy", "layers": 2, "pose_noise": 0.003, "yaw_noise": 0.05, "noise_copies": 2}
POLICY |= {"outlier_fraction": 0.0, "outlier_noise": 0.03}


def test_the_perception_estimates_the_subgoals_target_and_the_policy_reads_it_from_there(
    zone_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """put_box_in_zone: `carry red_box to green_zone` has the zone as its target. With learner.target the perception
    is also trained on the zone's true centre, and the vision policy's target slot holds the estimate, never a pose."""
    from engine.types import ActRequest, Plan
    from learning import features as F
    from learning import vision_policy as VP
    from learning.actor import LearnedActor
    from learning.lerobot import open_dataset
    from learning.train import train
    from learning.vision_train import aux_of

    ds = open_dataset(zone_dataset)
    aux, found = aux_of(ds)
    texts = np.array([ds.tasks[i] for i in ds.frames.column("task_index").to_numpy()])
    carry = texts == "carry red_box to green_zone"
    assert carry.any() and found[carry, 1].all() and not found[texts == "approach red_box", 1].any()
    np.testing.assert_allclose(aux[carry, 7:], ds.column("privileged.green_zone/position")[carry], atol=1e-6)
    np.testing.assert_allclose(aux[:, :3], ds.column("privileged.red_box/position"), atol=1e-6)

    train({**TINY_VISION, "target": True}, str(zone_dataset), tmp_path / "perception", seed=0, progress=False, log=lambda m: None)
    cfg = json.loads((tmp_path / "perception" / "checkpoint" / "config.json").read_text())
    metrics = json.loads((tmp_path / "perception" / "metrics.json").read_text())
    assert cfg["aux_dim"] == 10 and metrics["eval_aux_target_xy_mm_median"] > 0
    policy = {**POLICY, "perception": str(tmp_path / "perception" / "checkpoint")}
    train(policy, str(zone_dataset), tmp_path / "policy", seed=0, progress=False, log=lambda m: None)
    actor = LearnedActor.load(tmp_path / "policy" / "checkpoint")
    assert isinstance(actor, VP.VisionPolicyActor) and actor.perception.target

    encoded: list[dict[str, Any]] = []
    encode = F.encode
    monkeypatch.setattr(F, "encode", lambda obs, *a: encoded.append(dict(obs)) or encode(obs, *a))
    plan = Plan.from_texts(["approach red_box", "carry red_box to green_zone"])
    obs = {k: ds.column(f"observation.features.{k}")[0] for k in actor.state_keys} | {"front_close": np.zeros((64, 64, 3), np.uint8)}
    for sub in plan.subgoals:
        actor.act(ActRequest("put the red box in the green zone", sub, dict(obs), 16, plan=plan.subgoals, task="put_box_in_zone"))
    estimated = [{k for k in e if not k.startswith(PROPRIO)} for e in encoded[1::2]]  # [0::2]: the perception's own encode
    assert estimated[0] == {"red_box/position", "red_box/orientation"}  # the estimate, never a camera or true pose
    assert estimated[1] == estimated[0] | {"green_zone/position", "green_zone/orientation"}


def test_an_entity_query_asks_the_perception_about_the_object_and_the_target_by_name(
    zone_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """learner.query=entity: the perception is trained on one entity's name and true pose at a time (never a
    subgoal text), and the vision policy asks it about the subgoal's object, then its target, each by name."""
    from engine import ConfigError
    from engine.types import ActRequest, Plan
    from learning import vision_policy as VP
    from learning.actor import LearnedActor
    from learning.lerobot import open_dataset
    from learning.train import train
    from learning.vision_train import entity_targets

    ds = open_dataset(zone_dataset)
    names, aux, found = entity_targets(ds)
    assert {"red_box", "green_zone"} <= set(names)
    zone, box = names.index("green_zone"), names.index("red_box")
    assert found[:, zone].all() and found[:, box].all()
    np.testing.assert_allclose(aux[zone, :, :3], ds.column("privileged.green_zone/position"), atol=1e-6)
    np.testing.assert_allclose(aux[box, :, :3], ds.column("privileged.red_box/position"), atol=1e-6)

    asked: list[list[str]] = []
    ask = VP.Perception._ask
    monkeypatch.setattr(
        VP.Perception, "_ask", lambda self, images, state, texts, *a: asked.append(list(texts)) or ask(self, images, state, texts, *a)
    )
    train({**TINY_VISION, "query": "entity"}, str(zone_dataset), tmp_path / "perception", seed=0, progress=False, log=lambda m: None)
    cfg = json.loads((tmp_path / "perception" / "checkpoint" / "config.json").read_text())
    metrics = json.loads((tmp_path / "perception" / "metrics.json").read_text())
    assert cfg["query"] == "entity" and cfg["aux_dim"] == 7 and set(cfg["entities"]) == set(names)
    assert metrics["eval_aux_xy_mm_median.green_zone"] > 0 and metrics["eval_aux_xy_mm_median.red_box"] > 0
    with pytest.raises(ConfigError, match=r"no trained action head"):  # a perception is no actor
        LearnedActor.load(tmp_path / "perception" / "checkpoint")
    with pytest.raises(ConfigError, match=r"learner.query.*'both' is not a query"):
        train({**TINY_VISION, "query": "both"}, str(zone_dataset), tmp_path / "bad", seed=0, progress=False, log=lambda m: None)

    train(
        {**POLICY, "perception": str(tmp_path / "perception" / "checkpoint")},
        str(zone_dataset),
        tmp_path / "policy",
        seed=0,
        progress=False,
        log=lambda m: None,
    )
    texts = [ds.tasks[i] for i in ds.frames.column("task_index").to_numpy()]
    estimated = [t for batch in asked for t in batch]
    assert len(estimated) == len(texts) + texts.count("carry red_box to green_zone")  # the object of each frame; the zone where named
    assert set(estimated) == {"red_box", "green_zone"}

    actor = LearnedActor.load(tmp_path / "policy" / "checkpoint")
    assert isinstance(actor, VP.VisionPolicyActor) and actor.perception.query == "entity"
    plan = Plan.from_texts(["approach red_box", "carry red_box to green_zone"])
    obs = {k: ds.column(f"observation.features.{k}")[0] for k in actor.state_keys} | {"front_close": np.zeros((64, 64, 3), np.uint8)}
    asked.clear()
    for sub in plan.subgoals:
        actor.act(ActRequest("put the red box in the green zone", sub, dict(obs), 16, plan=plan.subgoals, task="put_box_in_zone"))
    assert asked == [["red_box"], ["red_box"], ["green_zone"]]


def test_the_estimate_cache_reads_back_what_it_estimated_and_estimates_again_what_it_cannot_trust(
    vision_trained: Path, vision_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """learner.estimate_cache: a second pass over the same episodes asks the perception nothing and returns the same
    estimates; a damaged entry, or another perception, is estimated afresh."""
    from learning import checkpoint as ck
    from learning import vision_policy as VP
    from learning.lerobot import open_dataset

    ds = open_dataset(vision_dataset)
    perception = VP.Perception.load(vision_trained / "checkpoint")
    episodes = np.arange(ds.episodes.num_rows)
    plain = VP.estimate_dataset(perception, ds, episodes, lambda m: None)
    asked: list[int] = []
    ask = VP.Perception._ask
    monkeypatch.setattr(VP.Perception, "_ask", lambda self, images, *a: asked.append(len(images)) or ask(self, images, *a))
    logs: list[str] = []
    first = VP.estimate_dataset(perception, ds, episodes, logs.append, tmp_path / "cache")
    assert sum(asked) == ds.frames.num_rows and logs[-1].startswith("perception: 0 of 2 episodes read")
    asked.clear()
    second = VP.estimate_dataset(perception, ds, episodes, logs.append, tmp_path / "cache")
    assert asked == [] and logs[-1].startswith("perception: 2 of 2 episodes read")
    for a, b, c in zip(plain, first, second):
        np.testing.assert_array_equal(a, b)
        np.testing.assert_array_equal(b, c)

    entries = sorted((tmp_path / "cache" / perception.digest).glob("*.npz"))
    assert len(entries) == 2
    entries[0].write_bytes(b"not an npz")
    third = VP.estimate_dataset(perception, ds, episodes, logs.append, tmp_path / "cache")
    assert 0 < sum(asked) < ds.frames.num_rows and logs[-1].startswith("perception: 1 of 2 episodes read")
    np.testing.assert_array_equal(third[0], plain[0])

    tensors, config = ck.load(vision_trained / "checkpoint")
    assert VP.Perception.from_tensors(tensors, config, vision_trained).digest == perception.digest
    name = next(k for k in sorted(tensors) if k.startswith("net.aux."))
    tensors[name] = tensors[name] + 0.01  # another perception: its estimates are not these
    other = VP.Perception.from_tensors(tensors, config, vision_trained)
    assert other.digest != perception.digest
    asked.clear()
    VP.estimate_dataset(other, ds, episodes, logs.append, tmp_path / "cache")
    assert sum(asked) == ds.frames.num_rows and logs[-1].startswith("perception: 0 of 2 episodes read")


def _one_line_exit2(proc: Any, *needles: str) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def test_poses_are_refused_at_deployment_and_in_training(vision_trained: Path, dataset: Path, tmp_path: Path, run_esk: Any) -> None:
    from engine import ConfigError
    from engine.types import ActRequest, Plan
    from learning.actor import LearnedActor
    from learning.train import train

    ckpt = f"actor.checkpoint={vision_trained / 'checkpoint'}"
    run = ["run", "actor=learned", ckpt, "run.episodes=1", f"hydra.run.dir={tmp_path / 'r'}"]
    _one_line_exit2(run_esk(*run, *VISION_ENV, "env.prop_features=true"), "env.prop_features", "object poses")
    _one_line_exit2(run_esk(*run), "env.vision", "env.vision=true env.image_size=64")
    _one_line_exit2(run_esk(*run, "env.vision=true", "env.image_size=84"), "env.image_size", "64")
    # following the advice makes the error go away
    assert run_esk(*run, *VISION_ENV).returncode == 0
    actor = LearnedActor.load(vision_trained / "checkpoint")
    plan = Plan.from_texts(["approach brick", "lift brick"])
    obs = {k: np.zeros(1) for k in actor.state_keys} | {"front_close": np.zeros((64, 64, 3), np.uint8), "brick/position": np.zeros(3)}
    with pytest.raises(ConfigError, match=r"brick/position.*must not see object poses"):
        actor.act(ActRequest("lift the brick", plan.subgoals[0], obs, 16, plan=plan.subgoals, task="lift_brick"))
    # a dataset whose observations carry poses (a features collection) is no vision training data
    with pytest.raises(ConfigError, match=r"object poses \(brick/"):
        train(dict(TINY_VISION), str(dataset), tmp_path / "t", progress=False, log=lambda m: None)


def test_safetensors_whose_header_length_starts_with_0x80_is_not_taken_for_a_pickle(tmp_path: Path) -> None:
    """Found training the vision actor: a header of 128 + 256·k bytes starts the file with the pickle byte 0x80."""
    import torch
    from safetensors.torch import save_file

    from learning.checkpoint import _is_pickle

    for n in range(1, 400):  # tensor names of growing length until the header length's low byte is 0x80
        path = tmp_path / "m.safetensors"
        save_file({"x" * n: torch.zeros(1)}, str(path))
        if path.read_bytes()[0] == 0x80:
            break
    assert path.read_bytes()[0] == 0x80 and not _is_pickle(path)
    torch.save({"x": torch.zeros(1)}, tmp_path / "p.pt")
    assert _is_pickle(tmp_path / "p.pt")


def test_yuv444p_videos_keep_the_colour_of_a_small_object(vision_run: Path, vision_dataset: Path, tmp_path: Path) -> None:
    """yuv420p (lerobot's default) halves the colour resolution: the brick's pixels come back far off; yuv444p keeps them."""
    import av

    from learning.build import build
    from learning.lerobot import open_dataset
    from learning.record import load_recording

    build([str(vision_run)], tmp_path / "444", pix_fmt="yuv444p", progress=False, log=lambda m: None)
    cam = "observation.images.front_close"
    info = json.loads((tmp_path / "444" / "meta" / "info.json").read_text())
    assert info["features"][cam]["info"]["video.pix_fmt"] == "yuv444p"
    with av.open(str(tmp_path / "444" / info["video_path"].format(video_key=cam, chunk_index=0, file_index=0))) as c:
        assert c.streams.video[0].format.name == "yuv444p"
    raw = load_recording(vision_run / "recordings" / "episode_0000.npz")[1]["frame/obs/front_close"].astype(int)
    brick = (raw[..., 0] > 150) & (raw[..., 1] < 80)
    err = {d: np.abs(open_dataset(d).video(cam, 0).astype(int) - raw)[brick].mean() for d in (vision_dataset, tmp_path / "444")}
    assert err[tmp_path / "444"] < 8 < err[vision_dataset], err


def test_a_frame_stride_trains_on_every_kth_frame_of_each_episode(vision_dataset: Path, tmp_path: Path) -> None:
    """learner.frame_stride=k keeps frames 0, k, 2k, ... of each episode (and decodes only those); 0 is refused."""
    from engine import ConfigError
    from learning.lerobot import open_dataset
    from learning.train import train
    from learning.vision_train import vision_job

    ds = open_dataset(vision_dataset)
    full = vision_job({**TINY_VISION, "frame_stride": 1}, str(vision_dataset), 0, lambda m: None)
    job = vision_job({**TINY_VISION, "frame_stride": 3}, str(vision_dataset), 0, lambda m: None)
    offset = ds.frames.column("frame_index").to_numpy()
    for rows, every in ((job.train_rows, full.train_rows), (job.eval_rows, full.eval_rows)):
        assert len(rows) and (offset[rows] % 3 == 0).all()
        np.testing.assert_array_equal(rows, every[offset[every] % 3 == 0])
    train({**TINY_VISION, "frame_stride": 3}, str(vision_dataset), tmp_path / "run", seed=0, progress=False, log=lambda m: None)
    assert json.loads((tmp_path / "run" / "checkpoint" / "config.json").read_text())["train_frames"] == len(job.train_rows)
    with pytest.raises(ConfigError, match=r"learner.frame_stride"):
        vision_job({**TINY_VISION, "frame_stride": 0}, str(vision_dataset), 0, lambda m: None)


def test_recordings_are_compressed_and_the_builder_reads_their_camera_frames_once(
    vision_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A recording's arrays are deflated (camera frames shrink ~5x), their headers give every shape without reading
    the data, and a build decompresses each episode's camera frames once, when its videos are written."""
    import zipfile

    from learning import build as B
    from learning.record import array_headers, load_recording

    recordings = sorted((vision_run / "recordings").glob("*.npz"))
    with zipfile.ZipFile(recordings[0]) as z:
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_DEFLATED}
    _, arrays = load_recording(recordings[0])
    headers = array_headers(recordings[0])
    assert {k: (v.shape, v.dtype) for k, v in arrays.items()} == {k: h for k, h in headers.items() if k != "meta"}
    cameras = sorted(B.camera_shapes(recordings[0]))
    assert cameras == ["frame/obs/front_close"] and headers[cameras[0]][0][1:] == (64, 64, 3)

    reads: list[tuple[str, list[str]]] = []
    real = B.load_recording
    monkeypatch.setattr(B, "load_recording", lambda p, keys=None: reads.append((Path(p).name, list(keys or arrays))) or real(p, keys))
    B.build([str(vision_run)], tmp_path / "ds", progress=False, log=lambda m: None)
    for rec in recordings:
        assert [keys for name, keys in reads if name == rec.name and cameras[0] in keys] == [cameras]


def test_a_rebuild_keeps_each_episodes_video_only_where_the_same_recording_wrote_it(
    vision_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Building again into the same dir reads no camera frame (the videos and their per-episode statistics, kept in
    the episodes table as lerobot writes them, are reused) and gives the same dataset; with the runs in another order
    each episode's video is written again from its own recording."""
    import shutil

    from learning import build as B
    from learning.lerobot import open_dataset

    runs = []
    for i, rec in enumerate(sorted((vision_run / "recordings").glob("*.npz"))):
        (tmp_path / f"run{i}" / "recordings").mkdir(parents=True)
        shutil.copy(rec, tmp_path / f"run{i}" / "recordings" / rec.name)
        runs.append(str(tmp_path / f"run{i}"))
    reads: list[list[str]] = []
    real = B.load_recording
    monkeypatch.setattr(B, "load_recording", lambda p, keys=None: reads.append(list(keys or [])) or real(p, keys))

    def build(order: list[str]) -> tuple[int, dict[str, Any], list[int]]:
        reads.clear()
        B.build(order, tmp_path / "ds", progress=False, log=lambda m: None)
        ds = open_dataset(tmp_path / "ds")
        frames = [len(ds.video("observation.images.front_close", e)) for e in range(ds.episodes.num_rows)]
        return sum("frame/obs/front_close" in k for k in reads), json.loads((tmp_path / "ds/meta/stats.json").read_text()), frames

    first = build(runs)
    assert first[0] == 2
    again = build(runs)
    assert again[0] == 0 and again[1] == first[1] and again[2] == first[2]
    swapped = build(runs[::-1])
    assert swapped[0] == 2 and swapped[2] == first[2][::-1]


@pytest.fixture(scope="module")
def cued_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """cued_zone seeds 0 and 1 with camera images (a blue cue, then a red one), recorded with the expert."""
    return _camera_dataset(tmp_path_factory, "cued_zone")


def test_a_vision_policy_remembers_what_its_first_request_showed(
    cued_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """cued_zone: the cue is lit only for the first steps, and a vision request carries no remembered zone (the loop
    remembers from poses). The zone the cue stands for is a training target; the vision policy asks its perception
    about `cued_zone` once, on the episode's first request, and keeps that answer (its head is trained on the same:
    each episode's first frame's answer), until the next episode."""
    from engine.types import ActRequest, Plan
    from learning import features as F
    from learning import vision_policy as VP
    from learning.actor import LearnedActor
    from learning.lerobot import open_dataset
    from learning.samples import request_rows
    from learning.train import train
    from learning.vision_train import episode_images, row_roles

    ds = open_dataset(cued_dataset)
    assert ds.info["embodiedskills"]["memory"] == ["cued_zone"]
    assert not [k for k in ds.info["features"] if k.startswith("observation.features.cued_zone")]  # never an input
    ep = ds.episodes.to_pydict()
    box, zone = ds.column("privileged.box/position"), ds.column("privileged.cued_zone/position")
    for e in range(2):  # the zone the cue stood for, every frame: where the expert left the box
        lo, hi = ep["dataset_from_index"][e], ep["dataset_to_index"][e]
        assert ep["success"][e] and np.ptp(zone[lo:hi], axis=0).max() == 0.0
        assert np.abs(box[hi - 1, :2] - zone[lo, :2]).max() < 0.05
    assert zone[0, 0] > 0 > zone[ep["dataset_from_index"][1], 0]  # seed 0 blue (right), seed 1 red (left)

    train({**TINY_VISION, "query": "entity"}, str(cued_dataset), tmp_path / "perception", seed=0, progress=False, log=lambda m: None)
    perception = VP.Perception.load(tmp_path / "perception" / "checkpoint")
    assert "cued_zone" in perception.config["entities"]
    req = request_rows(ds)
    _, targets = row_roles(req)
    _, _, tpos = VP.estimate_dataset(perception, ds, np.arange(2), lambda m: None, memory=["cued_zone"])
    state = {k: ds.column(f"observation.features.{k}") for k in perception.state_keys}
    for e in range(2):
        lo, hi = ep["dataset_from_index"][e], ep["dataset_to_index"][e]
        images = episode_images(ds, [f"observation.images.{c}" for c in perception.cameras], e, perception.crop, 0)
        first = perception._ask(
            images[:1],
            {k: v[lo : lo + 1] for k, v in state.items()},
            ["cued_zone"],
            req["task"][lo : lo + 1],
            req["subgoal_index"][lo : lo + 1],
            req["chunks_on_subgoal"][lo : lo + 1],
        )[0, :3]
        rows = lo + np.flatnonzero(np.asarray(targets[lo:hi], dtype=object) == "cued_zone")
        assert len(rows) and np.abs(tpos[rows] - first).max() < 1e-9
    _, _, plain = VP.estimate_dataset(perception, ds, np.arange(2), lambda m: None)
    assert np.abs(plain[rows] - plain[rows[0]]).max() > 0  # asked on each frame, the answer would change

    policy = {**POLICY, "query": "entity", "perception": str(tmp_path / "perception" / "checkpoint")}
    train(policy, str(cued_dataset), tmp_path / "policy", seed=0, progress=False, log=lambda m: None)
    actor = LearnedActor.load(tmp_path / "policy" / "checkpoint")
    assert isinstance(actor, VP.VisionPolicyActor) and actor.memory == {"cued_zone"}
    asked: list[list[str]] = []
    ask = VP.Perception._ask
    monkeypatch.setattr(
        VP.Perception, "_ask", lambda self, images, state, texts, *a: asked.append(list(texts)) or ask(self, images, state, texts, *a)
    )
    encoded: list[dict[str, Any]] = []
    encode = F.encode
    monkeypatch.setattr(F, "encode", lambda obs, *a: encoded.append(dict(obs)) or encode(obs, *a))
    plan = Plan.from_texts(["approach box", "carry box to cued_zone"])
    proprio = {k: ds.column(f"observation.features.{k}")[0] for k in actor.state_keys}
    rng = np.random.default_rng(0)

    def act(sub: Any) -> np.ndarray:
        frame = rng.integers(0, 255, (64, 64, 3), dtype=np.uint8)  # each request shows another picture
        actor.act(
            ActRequest(
                "put the box in the zone whose colour the cue showed",
                sub,
                {**proprio, "front_close": frame},
                16,
                plan=plan.subgoals,
                task="cued_zone",
            )
        )
        return encoded[-1].get("cued_zone/position")

    actor.reset(0)
    assert act(plan.subgoals[0]) is None and asked == [["cued_zone"], ["box"]]  # remembered before the cue goes dark
    kept = [act(plan.subgoals[1]) for _ in range(3)]
    assert all(np.array_equal(k, kept[0]) for k in kept) and asked.count(["cued_zone"]) == 4  # asked, never read
    np.testing.assert_allclose(kept[0][0], actor._remembered["cued_zone"][0])
    actor.reset(1)
    act(plan.subgoals[1])
    assert not np.array_equal(encoded[-1]["cued_zone/position"], kept[0])  # a new episode remembers its own first picture


def test_a_perception_learns_a_memory_name_from_the_first_frames_only(cued_dataset: Path) -> None:
    """`cued_zone` is asked of an episode's first frame when deployed (the cue is dark after a few steps): an
    entity-query perception is trained and evaluated on it over each episode's first learner.memory_frames frames
    only, those frames kept whatever the stride, and a frame that shows it is asked about it; 0 frames is refused."""
    import torch

    from engine import ConfigError
    from learning import features as F
    from learning.lerobot import open_dataset
    from learning.vision_train import remembered_frames, vision_job

    found = np.ones((6, 2), bool)  # two episodes of three frames; entity 1 a memory name
    kept = remembered_frames(found, np.array([1]), np.array([0, 0, 0, 1, 1, 1]), np.array([0, 3]), 2)
    np.testing.assert_array_equal(kept, [0, 1, 3, 4])
    assert found[:, 0].all() and found[:, 1].tolist() == [True, True, False, True, True, False]

    ds = open_dataset(cued_dataset)
    offset = ds.frames.column("frame_index").to_numpy()
    learner = {**TINY_VISION, "query": "entity", "frame_stride": 5, "memory_frames": 3, "eval_fraction": 0.5}
    job = vision_job(learner, str(cued_dataset), 0, lambda m: None)
    assert job.config["memory"] == ["cued_zone"] and job.config["memory_frames"] == 3
    assert {"red", "blue"} <= set(job.config["vocab"])  # zones no subgoal names are asked for by their own words
    assert not {"red", "blue"} & set(vision_job({**learner, "query": "subgoal"}, str(cued_dataset), 0, lambda m: None).config["vocab"])
    for rows in (job.train_rows, job.eval_rows):
        assert sorted(set(offset[rows][offset[rows] < 5].tolist())) == [0, 1, 2]  # the first three, then every 5th
        assert (offset[rows][offset[rows] >= 5] % 5 == 0).all()
    asked: list[torch.Tensor] = []
    forward = job.net.forward
    job.net.forward = lambda images, feats, text, task: asked.append(text) or forward(images, feats, text, task)
    first = job.train_rows[offset[job.train_rows] < 3]
    job.loss_on(first, True)
    cue = torch.from_numpy(F.Vocab(job.config["vocab"][2:]).ids("cued_zone", 8))
    assert all(torch.equal(t, cue) for t in asked[0])  # each of the first frames asked about the cue's zone
    with torch.no_grad():
        assert set(job.eval_metrics(job.eval_rows)) >= {"aux_xy_mm_median.cued_zone", "aux_xy_mm_median.box"}
    with pytest.raises(ConfigError, match=r"learner.memory_frames"):
        vision_job({**learner, "memory_frames": 0}, str(cued_dataset), 0, lambda m: None)
