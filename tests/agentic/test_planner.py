"""The learned planner: ``esk train learner=planner`` writes budgets.json (chunks per verb seen in the demonstrations)
and a checkpoint; ``planner=learned`` loads it into the loop and finishes an episode; it reads the instruction and the
observation only (not the template); bad input gets one-line errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from engine import ConfigError, build_loop, compose, validate_config
from learning.agentic.planner import LearnedPlanner, planner_data, train_planner
from tests.helpers import esk

TINY_PLANNER: dict[str, Any] = {
    "name": "planner",
    "steps": 150,
    "batch_size": 16,
    "lr": 1e-2,
    "weight_decay": 0.0,
    "hidden": 32,
    "emb": 16,
    "budget_weight": 1.0,
    "eval_fraction": 0.25,
    "eval_every": 50,
    "checkpoint_every": 50,
    "threads": 1,
    "resume": True,
    "quantile": 0.95,
    "slack": 1,
    "successes_only": True,
}


@pytest.fixture(scope="module")
def planner_run(toy_runs: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, Any]]:
    out = tmp_path_factory.mktemp("planner")
    m = train_planner(dict(TINY_PLANNER), [str(toy_runs["clean"]), str(toy_runs["drop"])], out, seed=0, log=lambda _: None)
    return out, m


def test_budgets_file_counts_the_demonstrations(planner_run: tuple[Path, dict[str, Any]], toy_runs: dict[str, Path]) -> None:
    from engine import read_trace
    from learning.agentic.samples import chunks_per_subgoal, run_traces

    out, m = planner_run
    stats = json.loads((out / "budgets.json").read_text())
    assert stats["budgets"] == m["budgets"] and stats["traces"] == 10
    traces = [p for d in ("clean", "drop") for _, p in run_traces([toy_runs[d]]) if read_trace(p).end.success]
    seen = [k for p in traces for t, k in chunks_per_subgoal(p) if t.startswith("carry")]
    assert seen and stats["budgets"]["carry"] == int(np.ceil(np.quantile(seen, 0.95))) + 1


def test_learned_planner_plans_from_instruction_and_observation(
    planner_run: tuple[Path, dict[str, Any]], toy_runs: dict[str, Path]
) -> None:
    out, m = planner_run
    planner = LearnedPlanner.load(out / "checkpoint")
    s = planner_data([str(toy_runs["clean"])], m["budgets"])[0]
    plan = planner.plan(s.instruction, [], s.observation)  # no template given: the plan comes from the model
    assert [g.text for g in plan] == s.plan  # one task: it has learned its plan in 150 steps
    assert [g.budget for g in plan] == s.budgets
    assert planner.plan(s.instruction, ["something else"], s.observation) == plan  # the template is not read
    assert m["train"]["plan_exact"] == 1.0


def test_learned_planner_in_the_loop(planner_run: tuple[Path, dict[str, Any]]) -> None:
    out, _ = planner_run
    v = validate_config(compose(["+experiment=toy", "planner=learned", f"planner.checkpoint={out / 'checkpoint'}", "run.progress=false"]))
    loop, comps = build_loop(v)
    try:
        result = loop.run_episode(100000, episode=0)
    finally:
        comps.env.close()
    assert result.reason == "finish" and result.success


def test_train_planner_through_the_cli_and_errors(toy_runs: dict[str, Path], tmp_path: Path) -> None:
    code, _, err = esk("train", "learner=planner", f"data=[{toy_runs['clean']}]", f"out={tmp_path / 'p'}", "learner.steps=5")
    assert code == 0, err[-1500:]
    assert (tmp_path / "p" / "budgets.json").is_file() and (tmp_path / "p" / "checkpoint" / "model.safetensors").is_file()
    code, _, err = esk("train", "learner=planner", f"data=[{tmp_path / 'nowhere'}]", f"out={tmp_path / 'q'}")
    assert code == 2 and "no such run dir" in err and "Traceback" not in err
    cfg = tmp_path / "p" / "checkpoint" / "config.json"
    cfg.write_text(json.dumps({**json.loads(cfg.read_text()), "format": "embodiedskills.learned_verifier"}))
    with pytest.raises(ConfigError, match="format"):
        LearnedPlanner.load(tmp_path / "p" / "checkpoint")
    code, _, err = esk("run", "+experiment=toy", "planner=learned", f"planner.checkpoint={tmp_path / 'missing'}")
    assert code == 2 and "planner.checkpoint" in err and "Traceback" not in err
    code, _, err = esk("run", "+experiment=toy", f"planner.budgets={tmp_path / 'missing.json'}")
    assert code == 2 and "planner.budgets" in err and "Traceback" not in err
