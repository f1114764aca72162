"""Every example runs as its README says (real dm_control physics), including the broken one."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from engine.record.trace import read_trace
from engine.registry import SKILLS
from tests.helpers import esk

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def test_custom_task_written_in_a_user_config_dir(tmp_path: Path) -> None:
    code, _, err = esk(
        "run",
        "--config-dir",
        str(EXAMPLES / "custom_task" / "configs"),
        "task=my_cylinder_to_zone",
        "run.episodes=2",
        f"hydra.run.dir={tmp_path}",
    )
    assert code == 0, err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["task"] == "my_cylinder_to_zone" and summary["successes"] == 2


def test_custom_skill_plugged_in_by_yaml_and_one_function(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ESK_PLUGINS", "my_skills")
    monkeypatch.syspath_prepend(str(EXAMPLES / "custom_skill"))
    try:
        code, _, err = esk(
            "run", "--config-dir", str(EXAMPLES / "custom_skill" / "configs"), "loop=with_settle", f"hydra.run.dir={tmp_path}"
        )
        assert code == 0, err
        summary = json.loads((tmp_path / "summary.json").read_text())
        assert summary["loop"] == "with_settle" and summary["successes"] == 1
        trace = read_trace(tmp_path / summary["episodes"][0]["trace"])
        motions = [e for e in trace.events if e.type == "artifact" and e.kind == "motion"]
        verifies = [e for e in trace.events if e.type == "skill" and e.skill == "verify_progress"]
        assert motions and len(motions) >= len(verifies)  # verify_progress never ran without a fresh motion report
    finally:
        SKILLS.unregister("settle_check")
        import engine.plugins

        engine.plugins._loaded.discard("my_skills")


def test_broken_example_is_refused_with_one_line() -> None:
    code, out, err = esk("check", "--config-dir", str(EXAMPLES / "broken" / "configs"), "loop=broken_loop")
    assert code == 2 and out == ""
    assert err == (
        "esk: config error: loop.skills.execute_chunk.reads[3]: skill 'execute_chunk' in phase 'execute' reads 'verification', "
        "which no skill can have produced on some path into 'execute' (it is written only in verify); "
        "move the read to loop.skills.execute_chunk.optional, or produce 'verification' in 'execute' or in every phase before it\n"
    )
