"""`esk dataset export format=chat`: rows load back with the real `datasets` library, images resolve, loss on the assistant."""

from __future__ import annotations

import json
from pathlib import Path

import datasets
from PIL import Image

from tests.agentic.conftest import esk, run_into


def _check(out: Path, counts: dict[str, int]) -> None:
    for comp, n in counts.items():
        ds = datasets.load_dataset("json", data_files=str(out / f"{comp}.jsonl"), split="train")
        assert ds.num_rows == n > 0
        for row in ds.select(range(min(5, n))):
            roles = [m["role"] for m in row["messages"]]
            assert roles == ["system", "user", "assistant"]
            assert [m["loss"] for m in row["messages"]] == [False, False, True]
            answer = json.loads(row["messages"][2]["content"][0]["text"])
            assert {"scheduler": "kind", "verifier": "verdict", "planner": "plan"}[comp] in answer
            for part in row["messages"][1]["content"]:
                if part["type"] == "image":
                    assert part["image"] in row["images"]
            for img in row["images"]:
                with Image.open(out / img) as im:
                    assert im.size[0] > 0


def test_export_toy_runs(toy_runs: dict[str, Path], tmp_path: Path) -> None:
    out = tmp_path / "chat"
    proc = esk("dataset", "export", "format=chat", str(toy_runs["drop"]), str(toy_runs["random"]), f"out={out}")
    assert proc.returncode == 0, proc.stderr
    counts = {c: sum(1 for _ in (out / f"{c}.jsonl").open()) for c in ("scheduler", "verifier", "planner")}
    _check(out, counts)
    rows = [json.loads(line) for line in (out / "scheduler.jsonl").open()]
    assert "Admissible:" in rows[0]["messages"][1]["content"][0]["text"]
    assert all("random" not in r["episode"] for r in rows)  # only the teacher's admitted decisions


def test_export_with_camera_images(tmp_path: Path) -> None:
    run = tmp_path / "vision"
    run_into(run, ["task=lift_brick", "env.vision=true", "run.episodes=1", "seed=11", "loop.budgets.steps=60"])
    from learning.agentic.chat import export_chat

    out = tmp_path / "chat"
    counts = export_chat([str(run)], out, ["verifier", "planner"])
    _check(out, counts)
    row = json.loads((out / "verifier.jsonl").open().readline())
    assert row["images"] and row["messages"][1]["content"][0]["type"] == "image"


def test_export_errors_are_one_line(tmp_path: Path) -> None:
    proc = esk("dataset", "export", "format=xml", str(tmp_path), f"out={tmp_path / 'o'}")
    assert proc.returncode == 2 and "format" in proc.stderr and "Traceback" not in proc.stderr
    proc = esk("dataset", "export", "format=chat", str(tmp_path / "missing"), f"out={tmp_path / 'o'}")
    assert proc.returncode == 2 and "no such run dir" in proc.stderr and "Traceback" not in proc.stderr
