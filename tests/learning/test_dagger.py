"""DAgger (``esk collect collect.teacher=expert``): the learned actor drives, the teacher's chunks are the labels.

One real lift_brick episode with the tiny trained actor: the recording marks whose chunk each request executed,
the learner never sees ``world``, the dataset's ``action.label`` column follows the recording, and training
learns from the teacher's frames only (labels stop where the learner's chunk starts)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from engine import ConfigError


@pytest.fixture(scope="module")
def relabelled(trained: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """One DAgger episode of lift_brick (the tiny actor drives, the expert labels) and its dataset; the requests each got."""
    from engine import compose, validate_config
    from learning.actor import LearnedActor
    from learning.build import build
    from learning.collect import collect
    from policies.expert import ScriptedExpert

    seen: dict[str, list[Any]] = {"learner": [], "teacher": []}
    mp = pytest.MonkeyPatch()
    for name, cls in (("learner", LearnedActor), ("teacher", ScriptedExpert)):
        original = cls.act

        def spy(self: Any, request: Any, _orig: Any = original, _name: str = name) -> Any:
            reply = _orig(self, request)
            seen[_name].append((request, np.array(getattr(reply, "actions", reply), dtype=np.float32)))
            return reply

        mp.setattr(cls, "act", spy)
    root = tmp_path_factory.mktemp("dagger")
    try:
        overrides = ["task=lift_brick", "run.episodes=1", "seed=7000", "actor=learned", f"actor.checkpoint={trained / 'checkpoint'}"]
        resolved = compose([*overrides, "collect.teacher=expert", "collect.teacher_share=0.5"])
        collect(validate_config(resolved), resolved, root / "run", log=lambda m: None)
    finally:
        mp.undo()
    build([str(root / "run")], root / "ds", progress=False, log=lambda m: None)
    return {"run": root / "run", "ds": root / "ds", "seen": seen}


def test_a_dagger_recording_marks_whose_chunk_ran_and_the_learner_never_gets_world(relabelled: dict[str, Any]) -> None:
    from learning.record import load_recording

    meta, arrays = load_recording(relabelled["run"] / "recordings" / "episode_0000.npz")
    labels = arrays["request/label"]
    seen = relabelled["seen"]
    assert meta["teacher"] == "expert"
    assert len(seen["learner"]) == len(seen["teacher"]) == len(labels) == len(meta["requests"])  # both asked every time
    assert labels.any() and not labels.all()  # seed 7000 draws both: a mix
    assert all(r.world is None for r, _ in seen["learner"]) and all(r.world is not None for r, _ in seen["teacher"])
    for i, label in enumerate(labels):  # the same request went to both; the executed chunk is the one the label names
        assert seen["learner"][i][0].request_id == seen["teacher"][i][0].request_id
        np.testing.assert_array_equal(arrays[f"request/chunk/{i}"], seen["teacher" if label else "learner"][i][1])
    assert len(arrays["frame/request"]) == meta["env_steps"]


def test_the_dataset_labels_follow_the_recording_and_training_learns_from_teacher_frames_only(
    relabelled: dict[str, Any], tiny: dict[str, Any], tmp_path: Path
) -> None:
    import json

    from learning.lerobot import open_dataset
    from learning.record import load_recording
    from learning.samples import build_samples, chunk_labels
    from learning.train import select_episodes, train, vocabulary

    _, arrays = load_recording(relabelled["run"] / "recordings" / "episode_0000.npz")
    ds = open_dataset(relabelled["ds"])
    expected = arrays["request/label"][arrays["frame/request"]]
    np.testing.assert_array_equal(ds.labels(), expected)
    assert ds.info["features"]["action.label"]["dtype"] == "bool"
    assert ds.episodes.column("teacher").to_pylist() == ["expert"]
    state_keys = list(ds.info["embodiedskills"]["state_keys"])
    s = build_samples(ds, state_keys, vocabulary(ds))
    rows = s.rows(np.array([0]))
    np.testing.assert_array_equal(rows, np.flatnonzero(expected))
    _, mask = chunk_labels(s.actions, s.segment_end, rows, 16)
    for r, m in zip(rows, mask, strict=True):
        assert s.labelled[r : r + int(m.sum())].all()  # a label never runs into the learner's frames
    assert select_episodes(ds, {"successes_only": True}).tolist() == [0]  # kept whatever its outcome
    assert select_episodes(ds, {"successes_only": True, "relabelled": False}).tolist() == []
    train({**tiny, "steps": 3, "eval_fraction": 0.0}, str(relabelled["ds"]), tmp_path / "t", progress=False, log=lambda m: None)
    cfg = json.loads((tmp_path / "t" / "checkpoint" / "config.json").read_text())
    assert cfg["train_frames"] == int(expected.sum())


def test_teacher_share_zero_runs_the_learner_and_one_the_teacher() -> None:
    from learning.dagger import TeacherMix

    class Stub:
        def __init__(self, value: float) -> None:
            self.value, self.worlds = value, []

        def available(self) -> bool:
            return True

        def act(self, request: Any) -> np.ndarray:
            self.worlds.append(request.world)
            return np.full((2, 9), self.value)

    from engine.types import ActRequest

    request = ActRequest(instruction="lift", subgoal=None, observation={}, horizon=2, world=object())
    for share, expect in ((0.0, 0.0), (1.0, 1.0)):
        learner, teacher = Stub(0.0), Stub(1.0)
        mix = TeacherMix(learner, teacher, share)
        mix.start(3)
        for _ in range(5):
            assert mix.act(request)[0, 0] == expect and mix.labelled is bool(expect)
        assert learner.worlds == [None] * 5 and all(w is request.world for w in teacher.worlds)
    draws = []
    for _ in range(2):  # the same seed draws the same mix
        mix = TeacherMix(Stub(0.0), Stub(1.0), 0.5)
        mix.start(11)
        draws.append([float(mix.act(request)[0, 0]) for _ in range(20)])
    assert draws[0] == draws[1] and 0 < sum(draws[0]) < 20


@pytest.mark.parametrize(
    ("overrides", "path"),
    [
        (["collect.teacher=nobody", "actor=learned", "actor.checkpoint=x"], "collect.teacher"),
        (["collect.teacher=expert"], "collect.teacher"),  # the run's actor is the expert itself
        (["collect.teacher=expert", "collect.teacher_share=1.5"], "collect.teacher_share"),
        (["+collect.teachr=expert"], "collect.teachr"),
    ],
)
def test_a_bad_collect_section_is_one_line_naming_the_key(overrides: list[str], path: str) -> None:
    from engine import compose
    from learning.dagger import collect_spec

    with pytest.raises(ConfigError) as e:
        collect_spec(compose(overrides))
    assert e.value.path == path


def test_esk_collect_refuses_a_bad_teacher_before_writing_anything(tmp_path: Path, run_esk: Any) -> None:
    proc = run_esk("collect", "task=lift_brick", "collect.teacher=expert", f"hydra.run.dir={tmp_path / 'run'}")
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "collect.teacher" in lines[0] and "Traceback" not in proc.stderr
    assert not (tmp_path / "run" / "recordings").exists()
