"""esk report: known numbers from a hand-built sweep, no double counting, resumable sweeps, plots."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

from rich.console import Console

from engine.app.config import ReportSpec
from engine.report.report import build_report, to_markdown
from engine.report.writer import write_report
from tests.helpers import esk


def row(seed: int, success: bool, **extra: Any) -> dict[str, Any]:
    base = {
        "episode": seed,
        "seed": seed,
        "success": success,
        "reason": "finish",
        "env_steps": 100,
        "decisions": 50,
        "blocked": 1,
        "chunks": 6,
        "recoveries": 1,
        "infra_failures": 0,
        "agent_failures": 0,
        "subgoals_done": 2 if success else 1,
        "subgoals_total": 2,
        "wall_s": 1.0,
        "time_s": {"env": 0.5, "actor": 0.2, "verifier": 0.1, "scheduler": 0.01, "engine": 0.05},
        "blocked_by_code": {"stale_input": 1},
        "failures_by_code": {} if success else {"object_dropped": 1},
        "infra_by_code": {},
    }
    base.update(extra)
    return base


def write_run(root: Path, name: str, task: str, ablation: str, rows: list[dict[str, Any]], chash: str = "h1") -> None:
    d = root / name
    d.mkdir(parents=True)
    (d / "summary.json").write_text(json.dumps({"task": task, "ablation": ablation, "config_hash": chash, "episodes": rows}))


def sweep(tmp_path: Path) -> Path:
    root = tmp_path / "sweep"
    write_run(root, "a_full", "lift", "full", [row(0, True), row(1, True), row(2, True), row(3, False)])
    write_run(root, "a_nov", "lift", "no_verify", [row(0, True), row(1, False)])
    write_run(root, "b_full", "place", "full", [row(0, True), row(1, False)])
    write_run(root, "b_nov", "place", "no_verify", [row(0, False), row(1, False)])
    write_run(root, "b_nov_again", "place", "no_verify", [row(1, False)])  # a re-run of seed 1: not a new episode
    return root


def test_report_numbers_from_a_hand_built_sweep(tmp_path: Path) -> None:
    rep = build_report(sweep(tmp_path))
    assert rep["tasks"] == ["lift", "place"] and rep["ablations"] == ["full", "no_verify"]
    assert rep["cells"]["lift"]["full"]["success_rate"] == 0.75
    assert rep["cells"]["place"]["no_verify"]["episodes"] == 2  # de-duplicated
    assert rep["macro"] == {"full": (0.75 + 0.5) / 2, "no_verify": (0.5 + 0.0) / 2}
    tot = rep["totals"]["full"]
    assert tot["episodes"] == 6 and tot["failures_by_code"] == {"object_dropped": 2} and tot["blocked_by_code"] == {"stale_input": 6}
    assert tot["time_s"]["env"] == 3.0 and tot["verification_errors"] == 2  # said finish, evaluator said no
    md = to_markdown(rep)
    assert "| lift | 75 (n=4) | 50 (n=2) |" in md and "| **macro avg.** | **62.5** | **25.0** |" in md


def test_report_writes_json_markdown_and_plots(tmp_path: Path) -> None:
    root = sweep(tmp_path)
    write_report(ReportSpec(dir=str(root), pages=0), Console(file=io.StringIO()))
    out = root / "report"
    assert json.loads((out / "report.json").read_text())["macro"]["full"] == 0.625
    for name in ("success_by_ablation", "success_by_task", "time_breakdown"):
        assert (out / "plots" / f"{name}.png").read_bytes()[:4] == b"\x89PNG"


def test_report_of_a_missing_dir_is_a_config_error() -> None:
    code, _, err = esk("report", "/no/such/dir")
    assert (
        code == 2
        and err
        == "esk: config error: report.dir: '/no/such/dir' is not a directory; give the run or sweep dir of `esk run` (it holds summary.json files)\n"
    )


def test_interrupted_sweep_resumes_without_losing_or_double_counting(tmp_path: Path) -> None:
    args = ["-m", "+experiment=toy", "task=toy_pick,toy_sort", "run.episodes=3", f"hydra.sweep.dir={tmp_path}", "hydra/launcher=basic"]
    assert esk("run", *args)[0] == 0
    summaries = sorted(tmp_path.rglob("summary.json"))
    assert len(summaries) == 2
    # interrupt: the second run lost its last two episodes (as if killed after episode 0)
    s = json.loads(summaries[1].read_text())
    s["episodes"] = s["episodes"][:1]
    s["complete"] = False
    summaries[1].write_text(json.dumps(s))
    rows = summaries[1].with_name("episodes.jsonl")  # what a resume reads: header line + one row per episode
    rows.write_text("".join(rows.read_text().splitlines(keepends=True)[:2]))
    code, out, _ = esk("run", *args)
    assert code == 0 and out.count("(from a previous run)") == 3 + 1
    for p in summaries:
        s = json.loads(p.read_text())
        assert s["complete"] and [e["seed"] for e in s["episodes"]] == [0, 1, 2]
    rep = build_report(tmp_path)
    assert all(rep["cells"][t]["full"]["episodes"] == 3 for t in ("toy_pick", "toy_sort"))


def test_runs_of_different_agents_are_columns_side_by_side_never_pooled(tmp_path: Path) -> None:
    """`esk report` over a dir holding the expert's and a learned actor's sweeps: one column each."""
    root = tmp_path / "both"
    for name, actor, wins in (("expert", "expert", [True, True]), ("learned", "learned", [True, False])):
        d = root / name / "lift"
        d.mkdir(parents=True)
        summary = {"task": "lift", "ablation": "full", "actor": actor, "verifier": "oracle", "config_hash": name}
        (d / "summary.json").write_text(json.dumps({**summary, "episodes": [row(i, w) for i, w in enumerate(wins)]}))
    rep = build_report(root)
    assert rep["ablations"] == ["full · actor=expert", "full · actor=learned"]
    assert [rep["cells"]["lift"][a]["success_rate"] for a in rep["ablations"]] == [1.0, 0.5]
    assert "| lift | 100 (n=2) | 50 (n=2) |" in to_markdown(rep)


def ablation_sweep(root: Path, actor: str, wins: dict[str, list[bool]], task: str = "lift", **header: Any) -> Path:
    """One agent's ablation sweep: full and no_subtask judged by the oracle, no_verify by the schedule."""
    for ablation, outcomes in wins.items():
        d = root / f"{task}_{ablation}"
        d.mkdir(parents=True)
        verifier = "schedule" if ablation in ("no_verify", "one_chunk") else "oracle"
        summary = {"task": task, "ablation": ablation, "actor": actor, "verifier": verifier, "config_hash": f"{actor}-{ablation}", **header}
        (d / "summary.json").write_text(json.dumps({**summary, "episodes": [row(100000 + i, w) for i, w in enumerate(outcomes)]}))
    return root


def test_one_sweep_has_a_column_per_ablation_whatever_verifier_each_judges_with(tmp_path: Path) -> None:
    rep = build_report(ablation_sweep(tmp_path / "expert", "expert", {"full": [True], "no_verify": [False]}))
    assert rep["ablations"] == ["full", "no_verify"]


def test_esk_report_of_two_sweep_dirs_puts_the_learned_table_beside_the_experts(tmp_path: Path) -> None:
    """`esk report EXPERT LEARNED`: one column per (ablation, agent), side by side; markdown, HTML (escaped) and JSON."""
    expert = ablation_sweep(tmp_path / "multirun" / "expert", "expert", {"full": [True, True], "no_verify": [True, False]}, task="<b>lift")
    learned = ablation_sweep(
        tmp_path / "multirun" / "learned",
        "learned",
        {"full": [True, False], "no_verify": [False, False]},
        task="<b>lift",
        calibration="learned_suite",
    )
    code, out, err = esk("report", str(expert), str(learned), "report.plots=false")
    assert code == 0, err
    columns = ["full · actor=expert", "full · actor=learned", "no_verify · actor=expert", "no_verify · actor=learned"]
    report = tmp_path / "multirun" / "report"  # the dir holding both
    rep = json.loads((report / "report.json").read_text())
    assert rep["ablations"] == columns and rep["roots"] == [str(expert), str(learned)]
    assert "| <b>lift | 100 (n=2) | 50 (n=2) | 50 (n=2) | 0 (n=2) |" in (report / "report.md").read_text()
    page = (report / "report.html").read_text()
    assert "<td>&lt;b&gt;lift</td><td>100 (n=2)</td><td>50 (n=2)</td><td>50 (n=2)</td><td>0 (n=2)</td>" in page and "<b>lift" not in page
    assert "full · actor=learned" in out and (report / "episodes").exists() is False  # no traces, no pages


def test_two_dirs_of_the_same_agent_stay_apart_by_dir_name(tmp_path: Path) -> None:
    a = ablation_sweep(tmp_path / "seeds_a", "learned", {"full": [True]})
    b = ablation_sweep(tmp_path / "seeds_b", "learned", {"full": [False]})
    rep = build_report([a, b])
    assert rep["ablations"] == ["full · seeds_a", "full · seeds_b"]
    assert [rep["cells"]["lift"][c]["success_rate"] for c in rep["ablations"]] == [1.0, 0.0]
    c = ablation_sweep(tmp_path / "other", "learned", {"full": [True]}, task="place")
    assert "cover different tasks" not in to_markdown(build_report([a, b]))
    assert "cover different tasks (tasks per column: full · other 1, full · seeds_a 1" in to_markdown(build_report([a, c, b]))
