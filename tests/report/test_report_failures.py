"""The report leads to the cause: failing seeds with reason, subgoal and page link; index failures first;
the plots; every string escaped. A hand-built sweep with real trace files (no simulator), and one real run."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from rich.console import Console

from engine.app.config import ReportSpec
from engine.record.trace import TraceWriter
from engine.report.writer import write_report
from engine.runtime.events import ChunkExecuted, EpisodeEnd, EpisodeStart, FailureRecorded

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
EVIL = "<script>alert(1)</script>"
STUCK = {"distance": 0.2931, "best": 0.2931, "trend": [0.2931, 0.2931, 0.2931], "target": [0.0, 0.0, 0.08]}


def _trace(path: Path, task: str, seed: int, success: bool) -> None:
    w = TraceWriter(path)
    w.on_event(EpisodeStart(0, task=task, seed=seed, instruction="put the box in the zone"))
    w.on_event(ChunkExecuted(3, skill="execute_chunk", horizon=16, executed=16, env_steps=16, subgoal="approach box"))
    if not success:
        w.on_event(FailureRecorded(5, phase="verify", source="verify_progress", code="no_progress", evidence=STUCK))
        w.on_event(
            FailureRecorded(
                9, phase="recover", source="runtime", code="budget_exhausted", evidence={"budget": "recoveries", "route": "recover"}
            )
        )
    w.on_event(EpisodeEnd(10, reason="finish" if success else "budget:recoveries", success=success, env_steps=16))
    w.close()


def _run(root: Path, task: str, outcomes: list[bool]) -> None:
    rows = []
    for seed, ok in enumerate(outcomes):
        trace = f"traces/episode_{seed:04d}.jsonl"
        _trace(root / trace, task, seed, ok)
        failure = (
            None
            if ok
            else {"subgoal": "approach box", "code": "no_progress", "words": "the hand stopped getting closer", "evidence": STUCK}
        )
        rows.append(
            {
                "episode": seed,
                "seed": seed,
                "success": ok,
                "reason": "finish" if ok else "budget:recoveries",
                "env_steps": 16,
                "decisions": 10,
                "blocked": 0,
                "chunks": 1,
                "recoveries": 0 if ok else 1,
                "infra_failures": 0,
                "agent_failures": 0 if ok else 1,
                "subgoals_done": 1,
                "subgoals_total": 2,
                "wall_s": 0.5,
                "time_s": {"env": 0.3, "actor": 0.1, "engine": 0.05},
                "blocked_by_code": {},
                "failures_by_code": {} if ok else {"no_progress": 1},
                "failures_by_verb": {} if ok else {"approach no_progress": 1},
                "infra_by_code": {},
                "trace": trace,
                "failure": failure,
            }
        )
    (root / "summary.json").write_text(json.dumps({"task": task, "ablation": "full", "config_hash": "h", "episodes": rows}))


@pytest.fixture
def report_dir(tmp_path: Path) -> Path:
    _run(tmp_path / "run", EVIL, [True, False, True])
    with open("/dev/null", "w") as sink:
        write_report(ReportSpec(dir=str(tmp_path / "run")), Console(file=sink))
    return tmp_path / "run" / "report"


def test_markdown_lists_the_failing_seed_with_reason_subgoal_and_page(report_dir: Path) -> None:
    md = (report_dir / "report.md").read_text()
    assert (
        "| full | 1 | budget:recoveries | approach box | no_progress | the hand stopped getting closer | [episode page](episodes/traces_episode_0001.html) |"
        in md
    )
    assert (report_dir / "episodes" / "traces_episode_0001.html").is_file()


def test_markdown_counts_the_agent_failures_by_verb(report_dir: Path) -> None:
    md = (report_dir / "report.md").read_text()
    assert "## Agent failures by verb (all tasks, most first)" in md and "| full | approach no_progress 1 |" in md


def test_index_lists_seed_outcome_reason_failures_first_and_escapes(report_dir: Path) -> None:
    index = (report_dir / "episodes" / "index.html").read_text()
    rows = [line for line in index.splitlines() if line.startswith("<tr class=")]
    assert [r.split("'")[1] for r in rows] == ["failure", "success", "success"]
    assert "<td>1</td><td>failure</td><td>budget:recoveries</td><td>approach box</td><td>no_progress</td>" in rows[0]
    assert "the hand stopped getting closer: 0.293 m from the target" in rows[0]  # the cause, not the budget that ran out after it
    assert EVIL not in index and "&lt;script&gt;" in index
    page = (report_dir / "episodes" / "traces_episode_0001.html").read_text()
    assert "<title>&lt;script&gt;alert(1)&lt;/script&gt; seed 1</title>" in page and f"<title>{EVIL}" not in page


def test_plots_are_written(report_dir: Path) -> None:
    for name in ("success_by_task", "success_by_ablation", "time_breakdown", "failures_by_code", "failures_by_subgoal"):
        assert (report_dir / "plots" / f"{name}.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed (.ci/run installs it)")
def test_a_real_failing_seed_is_listed_and_its_page_opens_in_headless_chromium(tmp_path: Path) -> None:
    esk = str(Path(sys.executable).with_name("esk"))
    run = tmp_path / "run"
    subprocess.run(
        [
            esk,
            "run",
            "task=put_box_in_zone",
            "run.episodes=2",
            "loop.budgets.recoveries=1",
            "loop.skills.recover.params.strategies.object_dropped=abort",
            "faults=[{kind: drop_held, on_verb: carry, chunk_on_subgoal: 1}]",
            f"hydra.run.dir={run}",
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    subprocess.run([esk, "report", str(run)], check=True, capture_output=True, timeout=300)
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run", f"--user-data-dir={tmp_path / 'profile'}", "--dump-dom"]
    index = subprocess.run(
        [CHROMIUM, *flags, (run / "report" / "episodes" / "index.html").as_uri()], capture_output=True, text=True, timeout=120, check=True
    ).stdout
    assert '<tr class="failure"><td>put_box_in_zone</td><td>0</td><td>failure</td>' in index
    page = subprocess.run(
        [CHROMIUM, *flags, (run / "report" / "episodes" / "traces_episode_0000.html").as_uri()],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    assert "failed on 'carry red_box to green_zone': object_dropped — the object left the hand" in page
