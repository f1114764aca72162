"""The four-way ablation table with a learned actor, as a user runs it: `esk run +experiment=ablation_table
actor=learned … calibration=learned_suite`; w/o Subtask loads the whole-task actor (`actor.task_checkpoint`), and a
subgoal-trained actor is never given instruction-only requests."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from tests.helpers import esk
from tests.learning.conftest import TINY


@pytest.fixture(scope="module")
def task_trained(dataset: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A whole-task actor (learner.conditioning=task) trained a few steps on the same data; its checkpoint dir."""
    from learning.train import train

    out = tmp_path_factory.mktemp("train_task") / "run"
    train({**TINY, "steps": 5, "conditioning": "task"}, str(dataset), out, seed=0, progress=False, log=lambda m: None)
    return out / "checkpoint"


def test_no_subtask_without_a_whole_task_actor_is_one_line_exit_2_until_task_checkpoint_is_set(trained: Path, task_trained: Path) -> None:
    args = ["check", "actor=learned", f"actor.checkpoint={trained / 'checkpoint'}", "ablation=no_subtask", "task=lift_brick"]
    code, out, err = esk(*args)
    assert code == 2 and out == ""
    assert err.strip().splitlines() == [
        (
            "esk: config error: actor.task_checkpoint: not set, and the loop tells the actor only the instruction "
            "(conditioning: task, as ablation=no_subtask sets), which actor.checkpoint was not trained on "
            "(learner.conditioning=subgoal); set actor.task_checkpoint=DIR to a checkpoint of `esk train "
            "learner.conditioning=task` on the same data"
        )
    ]
    code, _, err = esk(*args, f"actor.task_checkpoint={trained / 'checkpoint'}")  # a subgoal-trained one again
    assert code == 2 and "actor.task_checkpoint: " in err and "was trained with learner.conditioning=subgoal" in err
    code, _, err = esk(*args, f"actor.task_checkpoint={task_trained}")  # following the advice
    assert code == 0, err
    code, _, err = esk("check", "ablation=no_subtask", "task=lift_brick")  # the expert infers its stage: unchanged
    assert code == 0, err


def test_the_learned_ablation_table_runs_four_rows_in_the_calibrated_loop(
    trained: Path, task_trained: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.chdir(tmp_path)
    sweep = tmp_path / "multirun" / "ablation_table" / "learned"  # the experiment's dir for this actor
    code, _, err = esk(
        "run",
        "+experiment=ablation_table",
        "actor=learned",
        f"actor.checkpoint={trained / 'checkpoint'}",
        f"actor.task_checkpoint={task_trained}",
        "calibration=learned_suite",
        "task=lift_brick",
        "run.episodes=1",
        "seed=100000",
        "hydra/launcher=basic",
    )
    assert code == 0, err
    rows = {}
    for path in sweep.rglob("summary.json"):
        summary = json.loads(path.read_text())
        config = yaml.safe_load((path.parent / "config.yaml").read_text())
        rows[summary["ablation"]] = (summary, config)
    assert sorted(rows) == ["full", "no_subtask", "no_verify", "one_chunk"]
    for ablation, (summary, config) in rows.items():
        assert summary["actor"] == "learned" and summary["calibration"] == "learned_suite" and summary["episodes"][0]["chunks"] >= 1
        assert config["loop"]["skills"]["recover"]["params"]["strategies"]["budget_exhausted"] == "skip"
        oracle = ablation in ("full", "no_subtask")
        assert summary["verifier"] == ("oracle" if oracle else "schedule")
        assert (config["verifier"].get("tolerances", {}).get("xy") == 0.018) is oracle  # the calibrated oracle only
        assert config["loop"]["budgets"]["chunks_per_subgoal"] == (64 if ablation == "no_verify" else 4)  # the ablation wins
    assert rows["no_subtask"][1]["actor"]["conditioning"] == "task" and rows["full"][1]["actor"]["conditioning"] == "subgoal"
    code, _, err = esk("report", str(sweep), "report.plots=false", "report.pages=0")
    assert code == 0, err
    assert "| lift_brick | " in (sweep / "report" / "report.md").read_text()
