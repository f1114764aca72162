"""Datasets from runs: deployment-consistent samples, labels cut at subgoal boundaries, the LeRobot layout read back
independently, and one-line errors (exit 2) for corrupt, truncated, missing or mismatched data."""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest


def test_dataset_samples_equal_the_live_requests_field_by_field(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, collect_run: Any) -> None:
    """A spy on the expert keeps every request it got; the dataset's live frames equal them, in order, field by field."""
    from learning.build import build
    from learning.lerobot import FEATURE_PREFIX, open_dataset
    from policies.expert import ScriptedExpert

    seen: list[Any] = []
    original = ScriptedExpert.act

    def spy(self: Any, request: Any) -> Any:
        seen.append(request)
        return original(self, request)

    monkeypatch.setattr(ScriptedExpert, "act", spy)
    collect_run(tmp_path / "run", ["task=put_box_in_zone", "run.episodes=1", "seed=3"])
    build([str(tmp_path / "run")], tmp_path / "ds", progress=False, log=lambda m: None)
    ds = open_dataset(tmp_path / "ds")
    f = ds.frames.to_pydict()
    live = [i for i, flag in enumerate(f["request.live"]) if flag]
    assert len(seen) >= 6 and len(live) == len(seen)  # every chunk ran (the expert succeeds), one live frame per request
    for i, req in zip(live, seen):
        assert ds.tasks[f["task_index"][i]] == req.subgoal.text
        assert f["request.instruction"][i] == req.instruction
        assert f["request.task"][i] == req.task == "put_box_in_zone"
        assert f["request.subgoal_index"][i] == req.subgoal_index
        assert f["request.chunks_on_subgoal"][i] == req.chunks_on_subgoal
        assert f["request.horizon"][i] == req.horizon
        assert json.loads(f["request.plan"][i]) == [s.text for s in req.plan]
        assert json.loads(f["request.entities"][i]) == {k: list(v) for k, v in req.entities.items()}
        for key, value in req.observation.items():
            stored = np.asarray(f[FEATURE_PREFIX + key][i], dtype=np.float32)
            assert np.array_equal(stored, np.asarray(value, dtype=np.float32).reshape(-1)), key
        assert req.world is not None  # the expert is privileged; the dataset holds no world at all
    assert not [k for k in ds.frames.column_names if "world" in k]
    assert "green_zone/center" in seen[0].observation  # regions are observed (zones have no sensors)
    assert seen[0].entities["red_box"] == ("red_box/angular_velocity", "red_box/linear_velocity", "red_box/orientation", "red_box/position")


def test_features_of_a_dataset_frame_equal_those_of_the_live_request(trained: Path, dataset: Path, collected: Path) -> None:
    """Training features are computed by the code the deployed actor runs, from the same request fields."""
    from engine.types import ActRequest, Plan
    from learning.actor import LearnedActor
    from learning.lerobot import open_dataset
    from learning.record import load_recording
    from learning.samples import build_samples

    actor = LearnedActor.load(trained / "checkpoint")
    ds = open_dataset(dataset)
    s = build_samples(ds, actor.state_keys, actor.vocab)
    meta, arrays = load_recording(collected / "recordings" / "episode_0000.npz")
    live = np.flatnonzero(ds.frames.column("request.live").to_numpy())
    for r, i in enumerate(live[: len(meta["requests"])]):
        rec = meta["requests"][r]
        obs = {k[len("request/obs/") :]: v[r] for k, v in arrays.items() if k.startswith("request/obs/")}
        plan = Plan.from_texts(rec["plan"])
        req = ActRequest(
            instruction=rec["instruction"],
            subgoal=plan.subgoals[rec["subgoal_index"]],
            observation=obs,
            horizon=rec["horizon"],
            plan=plan.subgoals,
            subgoal_index=rec["subgoal_index"],
            chunks_on_subgoal=rec["chunks_on_subgoal"],
            task=rec["task"],
        )
        x, sub, task = actor.features(req)
        expect = (s.feats[i] - actor.norm["f_mean"]) / actor.norm["f_std"]
        np.testing.assert_allclose(x[0], expect, atol=1e-3, rtol=1e-4)
        assert np.array_equal(sub[0], s.subgoal_ids[i]) and np.array_equal(task[0], s.task_ids[i])


def test_chunk_labels_never_cross_a_subgoal_boundary(dataset: Path) -> None:
    from learning.lerobot import open_dataset
    from learning.samples import chunk_labels, segment_ends

    ds = open_dataset(dataset)
    episode = ds.frames.column("episode_index").to_numpy()
    segment = ds.frames.column("subgoal.segment").to_numpy()
    task = ds.frames.column("task_index").to_numpy()
    actions = ds.column("action")
    end = segment_ends(episode, segment)
    rows = np.arange(len(episode))
    labels, mask = chunk_labels(actions, end, rows, 16)
    cut = 0
    for t in rows:
        steps = t + np.flatnonzero(mask[t])
        assert steps[0] == t and np.all(np.diff(steps) == 1)  # a prefix of the next actions
        assert np.all(episode[steps] == episode[t]) and np.all(task[steps] == task[t])
        np.testing.assert_array_equal(labels[t][mask[t]], actions[steps])
        nxt = t + mask[t].sum()
        if mask[t].sum() < 16:
            cut += 1
            assert nxt == len(episode) or episode[nxt] != episode[t] or task[nxt] != task[t]  # stopped exactly at the boundary
    assert cut >= 4 * 15  # four subgoals per lift episode: the last 15 frames of each are cut


def test_lerobot_layout_reads_back_with_pyarrow_and_av(tmp_path: Path, dataset: Path, collect_run: Any) -> None:
    """An independent reader (pyarrow, av, json: not our reader) checks schema, episode index, stats and video frames."""
    import av

    root = dataset
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["total_episodes"] == 2 and info["fps"] == 25
    data = pq.read_table(root / info["data_path"].format(chunk_index=0, file_index=0))
    for key, feat in info["features"].items():
        assert key in data.column_names, key
        if feat["dtype"] == "float32" and key != "timestamp":
            assert data.schema.field(key).type.list_size == feat["shape"][0]
    assert info["features"]["language_persistent"]["dtype"] == "language"
    rows = data.column("language_persistent")[0].as_py()
    assert [r["style"] for r in rows] == ["plan", "subtask", "subtask", "subtask", "subtask"] and rows[2]["timestamp"] > 0
    assert data.num_rows == info["total_frames"] == sum(data.column("episode_index").to_numpy() >= 0)
    eps = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pydict()
    assert eps["episode_index"] == [0, 1] and eps["dataset_from_index"][0] == 0
    assert eps["dataset_to_index"][0] == eps["dataset_from_index"][1] and eps["dataset_to_index"][1] == data.num_rows
    assert eps["tasks"][0] == ["approach brick", "descend brick", "grasp brick", "lift brick"] and eps["success"] == [True, True]
    tasks = pq.read_table(root / "meta/tasks.parquet").to_pydict()
    assert sorted(tasks["task_index"]) == [0, 1, 2, 3]
    stats = json.loads((root / "meta" / "stats.json").read_text())
    assert stats["action"]["count"] == [data.num_rows]
    actions = np.stack(data.column("action").to_numpy(zero_copy_only=False))
    np.testing.assert_allclose(stats["action"]["mean"], actions.mean(0), atol=1e-4)
    np.testing.assert_allclose(stats["action"]["max"], actions.max(0), atol=1e-6)
    # a vision run: mp4 per episode, decoded by av, one frame per dataset frame
    from learning.build import build

    collect_run(tmp_path / "vis", ["task=lift_brick", "run.episodes=1", "seed=5", "env.vision=true", "env.image_size=64"])
    build([str(tmp_path / "vis")], tmp_path / "vds", progress=False, log=lambda m: None)
    vinfo = json.loads((tmp_path / "vds/meta/info.json").read_text())
    cam = "observation.images.front_close"
    assert vinfo["features"][cam]["dtype"] == "video" and vinfo["features"][cam]["shape"] == [64, 64, 3]
    assert not [k for k in vinfo["features"] if k.startswith("observation.features.brick")]  # no object pose in a vision dataset
    with av.open(str(tmp_path / "vds" / vinfo["video_path"].format(video_key=cam, chunk_index=0, file_index=0))) as c:
        n = sum(1 for _ in c.decode(video=0))
    assert n == vinfo["total_frames"] > 50


def _expect_exit2(proc: Any, *needles: str) -> None:
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def test_corrupt_truncated_missing_and_mismatched_datasets_fail_with_one_line(
    tmp_path: Path, dataset: Path, trained: Path, run_esk: Any
) -> None:
    esk = run_esk
    bad = tmp_path / "bad"
    args = ["learner.steps=1", f"out={tmp_path / 'out'}", "progress=false"]
    _expect_exit2(esk("train", f"data={tmp_path / 'nothing'}", *args), "nothing", "data")
    shutil.copytree(dataset, bad)
    (bad / "meta" / "info.json").unlink()
    _expect_exit2(esk("train", f"data={bad}", *args), "info.json", "info")
    shutil.rmtree(bad)
    shutil.copytree(dataset, bad)
    part = bad / "data/chunk-000/file-000.parquet"
    part.write_bytes(part.read_bytes()[: part.stat().st_size // 2])  # truncated
    _expect_exit2(esk("train", f"data={bad}", *args), "file-000.parquet", "data")
    shutil.rmtree(bad)
    shutil.copytree(dataset, bad)
    info = json.loads((bad / "meta/info.json").read_text())
    info["features"]["action"]["shape"] = [7]  # the spec says 7-D actions, the frames hold 9
    (bad / "meta/info.json").write_text(json.dumps(info))
    _expect_exit2(esk("train", f"data={bad}", *args), "action")
    # a checkpoint deployed on an env whose action spec differs
    from engine import ConfigError
    from learning.actor import LearnedActor

    class Env:
        class action_spec:
            shape = (7,)

    with pytest.raises(ConfigError, match="action_spec.shape"):
        LearnedActor.load(trained / "checkpoint", env=Env())
    _expect_exit2(esk("dataset", "build", str(tmp_path / "missing_run"), f"out={tmp_path / 'x'}"), "missing_run")
    rec = tmp_path / "run/recordings"
    rec.mkdir(parents=True)
    (rec / "episode_0000.npz").write_bytes(b"not a zip")
    _expect_exit2(esk("dataset", "build", str(tmp_path / "run"), f"out={tmp_path / 'x'}"), "episode_0000.npz", "recording")


def test_esk_collect_and_dataset_build_through_the_cli(tmp_path: Path, run_esk: Any) -> None:
    """The verbs as a user types them; the sweep dir of `esk collect -m` is one dataset."""
    proc = run_esk(
        "collect",
        "-m",
        "task=lift_brick,put_box_in_zone",
        "run.episodes=1",
        f"hydra.sweep.dir={tmp_path / 'sweep'}",
        "hydra/launcher=basic",
    )
    assert proc.returncode == 0, proc.stderr
    proc = run_esk("dataset", "build", str(tmp_path / "sweep"), f"out={tmp_path / 'ds'}", "progress=false")
    assert proc.returncode == 0, proc.stderr
    info = json.loads((tmp_path / "ds/meta/info.json").read_text())
    assert info["total_episodes"] == 2 and "observation.features.green_zone/center" in info["features"]
    eps = pq.read_table(tmp_path / "ds/meta/episodes/chunk-000/file-000.parquet").to_pydict()
    assert sorted(eps["task_name"]) == ["lift_brick", "put_box_in_zone"]
