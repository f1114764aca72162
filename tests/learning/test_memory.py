"""Memory reaches a learned actor through its request: a cue's zone and a start place, from observations only."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from learning import features as F
from learning.record import load_recording
from skills.memory import MemoryParams, memory_readings, remember
from tests.learning.conftest import collect_into

PARAMS = MemoryParams().model_dump()
ZONES = {
    "red_zone/center": np.array([-0.13, 0.14, 0.03]),
    "red_zone/half": np.array([0.05, 0.05, 0.03]),
    "red_zone/rgb": np.array([0.9, 0.1, 0.1]),
    "blue_zone/center": np.array([0.13, 0.14, 0.03]),
    "blue_zone/half": np.array([0.05, 0.05, 0.03]),
    "blue_zone/rgb": np.array([0.1, 0.2, 0.9]),
}
GROUNDING = {"box": {"kind": "prop"}, "cued_zone": {"kind": "alias"}, "box_start": {"kind": "place"}}


def test_the_cue_binds_the_zone_of_its_colour_and_is_kept_after_it_goes_dark() -> None:
    lit = {**ZONES, "cue/rgb": np.array([0.1, 0.2, 0.9])}
    first = {"box": {"position": np.array([0.01, -0.1, 0.02])}}
    memory = remember(None, lit, GROUNDING, first, PARAMS, step=0)
    assert memory["bound"]["cued_zone"]["is"] == "blue_zone" and memory["cue_step"] == 0
    np.testing.assert_allclose(memory["bound"]["box_start"]["center"], [0.01, -0.1, 0.02])
    dark = {**ZONES, "cue/rgb": np.zeros(3)}
    later = remember(memory, dark, GROUNDING, first, PARAMS, step=40)
    assert later["bound"]["cued_zone"]["is"] == "blue_zone" and later["cue_step"] == 0
    readings = memory_readings(later, dark)
    np.testing.assert_allclose(readings["cued_zone/center"], ZONES["blue_zone/center"])
    np.testing.assert_allclose(readings["box_start/half"], PARAMS["place_half"])


def test_nothing_is_bound_before_the_cue_is_seen_and_sensed_names_are_not_overridden() -> None:
    memory = remember(None, {**ZONES, "cue/rgb": np.zeros(3)}, GROUNDING, {}, PARAMS, step=0)
    assert memory["bound"] == {} and memory_readings(memory, ZONES) == {}
    red = remember(None, {**ZONES, "cue/rgb": np.array([0.85, 0.12, 0.1])}, GROUNDING, {}, PARAMS, step=0)
    assert red["bound"]["cued_zone"]["is"] == "red_zone"
    assert memory_readings(red, {"cued_zone/center": np.zeros(3)}) == {}  # a sensor reading wins over memory


@pytest.fixture(scope="module")
def memory_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """cued_zone seeds 0 and 1 (one cue of each colour) and return_box seed 0, recorded with the expert."""
    root = tmp_path_factory.mktemp("memory")
    collect_into(root / "cued", ["task=cued_zone", "run.episodes=2", "seed=0"])
    collect_into(root / "return", ["task=return_box", "run.episodes=1", "seed=0"])
    return {"cued": root / "cued", "return": root / "return"}


def test_the_request_carries_the_cued_zone_and_it_is_where_the_box_ended(memory_runs: dict[str, Path]) -> None:
    zones = set()
    for i in range(2):
        meta, a = load_recording(memory_runs["cued"] / "recordings" / f"episode_{i:04d}.npz")
        assert meta["success"] and meta["entity_kinds"]["cued_zone"] == "alias"
        center, half = a["request/obs/cued_zone/center"], a["request/obs/cued_zone/half"]
        assert np.ptp(center, axis=0).max() == 0.0  # every request, every chunk: the same remembered zone
        assert all("cued_zone/center" in r["entities"]["cued_zone"] for r in meta["requests"])
        # the evaluator (physics) said success: the box ended in the cued zone, so memory bound the right one
        final = a["frame/obs/box/position"][-1]
        assert np.all(np.abs(final[:2] - center[0][:2]) <= half[0][:2])
        zones.add(tuple(center[0]))
        # every frame carries it, also those inside a chunk (read from the sensors, which have no such key)
        assert len(a["frame/obs/cued_zone/center"]) == len(a["frame/action"])
    assert len(zones) == 2  # seeds 0 and 1 show different cues


def test_the_request_carries_the_box_start_seen_in_the_first_observation(memory_runs: dict[str, Path]) -> None:
    meta, a = load_recording(memory_runs["return"] / "recordings" / "episode_0000.npz")
    assert meta["success"]
    start = a["request/obs/box_start/center"]
    np.testing.assert_allclose(start, np.repeat(a["request/obs/box/position"][:1], len(start), axis=0))
    assert np.linalg.norm(a["request/obs/box/position"][len(start) // 2] - start[0]) > 0.05  # the box has moved by then
    feats = F.encode(
        {k: a[f"request/obs/{k}"][:1] for k in ("box/position", "box_start/center", "box_start/half")},
        [],
        "box",
        "box_start",
        np.zeros(1),
        np.zeros(1),
    )
    target = feats[0, F.SLOT : 2 * F.SLOT]
    assert target[14] == 1.0 and target[15] == 1.0  # the actor's target slot is filled, as a region


def test_memory_rows_in_the_dataset_read_back(memory_runs: dict[str, Path], tmp_path: Path) -> None:
    from learning.build import build

    def rows(out: Path, **kw: bool) -> list[list[dict]]:
        build([str(memory_runs["cued"]), str(memory_runs["return"])], out, language=True, progress=False, log=lambda m: None, **kw)
        t = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")
        ep = t.column("episode_index").to_numpy()
        return [t.column("language_persistent")[int(np.argmax(ep == i))].as_py() for i in range(3)]

    got = rows(tmp_path / "with")
    memory = [[r for r in ep if r["style"] == "memory"] for ep in got]
    assert [len(m) for m in memory] == [1, 1, 1] and all(m[0]["timestamp"] == 0.0 for m in memory)
    assert {memory[0][0]["content"].split(" at ")[0], memory[1][0]["content"].split(" at ")[0]} == {
        "cued_zone is red_zone",
        "cued_zone is blue_zone",
    }
    assert memory[2][0]["content"].startswith("box_start is at (")
    assert all(r["style"] != "memory" for ep in rows(tmp_path / "without", memory=False) for r in ep)


def test_a_task_without_memory_gets_no_memory_rows(dataset: Path) -> None:
    t = pq.read_table(dataset / "data" / "chunk-000" / "file-000.parquet")
    assert t.num_rows and all(r["style"] != "memory" for r in t.column("language_persistent")[0].as_py())
