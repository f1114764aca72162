"""Trace files: header, flushing, array sidecar, torn last line, schema check."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from engine.errors import EskError
from engine.record.trace import TraceWriter, read_trace
from engine.runtime.events import ArtifactWritten, DecisionMade, EpisodeStart, SkillRan


def test_events_are_on_disk_decision_by_decision(tmp_path: Path) -> None:
    """The header at once; a decision's events as soon as the next decision starts (one flush per decision)."""
    w = TraceWriter(tmp_path / "t.jsonl")
    w.on_event(EpisodeStart(0, task="t", seed=4))
    lines = (tmp_path / "t.jsonl").read_text().splitlines()
    assert len(lines) == 1 and json.loads(lines[0])["type"] == "header" and json.loads(lines[0])["schema"] == 1
    w.on_event(DecisionMade(1, phase="observe"))
    w.on_event(SkillRan(1, phase="observe", skill="capture_observation"))
    assert len((tmp_path / "t.jsonl").read_text().splitlines()) == 1  # the decision being made is not on disk yet
    w.on_event(DecisionMade(2, phase="observe"))
    lines = (tmp_path / "t.jsonl").read_text().splitlines()  # before close
    assert [json.loads(x)["type"] for x in lines] == ["header", "decision", "skill"]
    assert json.loads(lines[2])["skill"] == "capture_observation"
    w.close()
    assert len((tmp_path / "t.jsonl").read_text().splitlines()) == 4


def test_large_arrays_go_to_the_sidecar_by_reference(tmp_path: Path) -> None:
    w = TraceWriter(tmp_path / "t.jsonl", inline_max=16)
    image = np.arange(84 * 84 * 3, dtype=np.uint8).reshape(84, 84, 3)
    w.on_event(EpisodeStart(0))
    w.on_event(ArtifactWritten(1, kind="observation", value={"image": image, "small": np.ones(3)}))
    w.close()
    line = (tmp_path / "t.jsonl").read_text().splitlines()[1]
    assert len(line) < 400 and "__array_ref__" in line and (tmp_path / "t.arrays").stat().st_size == image.nbytes
    trace = read_trace(tmp_path / "t.jsonl")
    value = trace.value(trace.events[0])
    assert np.array_equal(value["image"], image) and value["image"].dtype == np.uint8
    assert np.array_equal(value["small"], np.ones(3))


def test_a_torn_last_line_leaves_a_readable_prefix(tmp_path: Path) -> None:
    w = TraceWriter(tmp_path / "t.jsonl")
    w.on_event(EpisodeStart(0))
    w.on_event(SkillRan(1, skill="a"))
    w.close()
    with (tmp_path / "t.jsonl").open("a") as f:
        f.write('{"type": "skill", "step": 2, "sk')  # the process died mid-write
    trace = read_trace(tmp_path / "t.jsonl")
    assert trace.truncated and [e.skill for e in trace.events] == ["a"]


def test_newer_schema_is_refused(tmp_path: Path) -> None:
    (tmp_path / "t.jsonl").write_text(json.dumps({"type": "header", "step": 0, "schema": 99}) + "\n")
    with pytest.raises(EskError, match="schema 99 is newer"):
        read_trace(tmp_path / "t.jsonl")


def test_missing_header_is_refused(tmp_path: Path) -> None:
    (tmp_path / "t.jsonl").write_text(json.dumps({"type": "skill", "step": 0}) + "\n")
    with pytest.raises(EskError, match="no trace header"):
        read_trace(tmp_path / "t.jsonl")
