"""The esk CLI as a user runs it: exit codes, one-line errors naming the key path, outputs."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from engine.record.trace import read_trace
from tests.helpers import esk, imports_in

ROOT = Path(__file__).resolve().parents[2]
ESK = str(Path(sys.executable).parent / "esk")
TOY = ["+experiment=toy"]


def test_check_prints_the_contract_table() -> None:
    code, out, err = esk("check")
    assert code == 0, err
    assert "execute_chunk" in out and "ok: loop 'default' — 6 phases, 9 skills, 10 routes" in out


ERRORS = {
    ("run.episodes=-1",): "esk: config error: run.episodes: Input should be greater than 0 (got -1)",
    (
        "run.episodes=abc",
    ): "esk: config error: run.episodes: Input should be a valid integer, unable to parse string as an integer (got 'abc')",
    ("run.epsiodes=3",): "esk: config error: run.epsiodes: unknown key; did you mean 'episodes'? to add a new key use +run.epsiodes=VALUE",
    ("task=lift_brik",): "esk: config error: task: unknown option 'lift_brik'; did you mean 'lift_brick'?",
    (
        "loop.skills.execute_chunk.reads=[subgoal,observation,readiness,verification]",
    ): "esk: config error: loop.skills.execute_chunk.reads[3]: skill 'execute_chunk' in phase 'execute' reads 'verification', which no skill can have produced on some path into 'execute' (it is written only in verify); move the read to loop.skills.execute_chunk.optional",
    ("loop.routes.advance.to=nowhere",): "esk: config error: loop.routes.advance.to: unknown phase 'nowhere'",
    (
        "~loop.routes.reobserve",
    ): "esk: config error: loop.skills.check_readiness.failures.robot_state_invalid.route: unknown route 'reobserve'; did you mean 'recover'?",
    (
        "loop.skills.execute_chunk.fn=execute_chunks",
    ): "esk: config error: loop.skills.execute_chunk.fn: unknown skill 'execute_chunks'; did you mean 'execute_chunk'?",
    (
        "actor.horizon=64",
    ): "esk: config error: loop.skills.execute_chunk.chunk.max_horizon: the actor's chunks (H=64) exceed max_horizon=32",
    ("run.episodes=[",): "esk: config error: bad override:",
    (
        "env=toy",
    ): "esk: config error: task.world: task 'lift_brick' is for env 'dm_control', but env is 'toy'; add env=dm_control to the command line",
    (
        "+experiment=toy",
        "env=dm_control",
    ): "esk: config error: task.world: task 'toy_pick' is for env 'toy', but env is 'dm_control'; add env=toy to the command line",
}


@pytest.mark.parametrize("args", sorted(ERRORS))
def test_invalid_config_is_one_line_exit_2(args: tuple[str, ...]) -> None:
    code, _, err = esk("check", *args)
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(ERRORS[args]), err


def test_producer_order_advice_fixes_it() -> None:
    """Before this check the loop compiled and every run ended 'stuck' with 0 env steps."""
    assert esk("check", "loop.skills.execute_chunk.reads=[subgoal,observation,readiness,verification]")[0] == 2
    assert esk("check", "loop.skills.execute_chunk.optional=[plan,verification]")[0] == 0


@pytest.mark.parametrize(
    ("bad", "hint", "good"),
    [
        ("run.epsiodes=3", "'episodes'", "run.episodes=3"),
        ("task=lift_brik", "'lift_brick'", "task=lift_brick"),
        ("scheduler=rul", "'rule'", "scheduler=rule"),
    ],
)
def test_following_the_hint_fixes_it(bad: str, hint: str, good: str) -> None:
    code, _, err = esk("check", bad)
    assert code == 2 and f"did you mean {hint}?" in err
    assert esk("check", good)[0] == 0


def test_unknown_verb() -> None:
    code, _, err = esk("chek")
    assert code == 2 and err.startswith(
        "esk: unknown verb 'chek'; did you mean 'check'?; verbs: check, graph, run, report"
    )  # then installed packages' verbs


def test_engine_imports_no_heavy_dependency() -> None:
    heavy = ("torch", "dm_control", "mujoco")
    for path, names in imports_in("engine"):
        assert not any(n.split(".")[0] in heavy for n in names), f"{path} imports {names}"
    probe = "import sys; from engine.app.cli import main\ntry: main(['check'])\nexcept SystemExit: pass\nprint([m for m in ('torch','dm_control','mujoco') if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]", "esk check imported a heavy dependency"


@pytest.mark.parametrize("fmt", ["mermaid", "dot", "json"])
def test_graph_text_formats(fmt: str) -> None:
    code, out, err = esk("graph", f"graph.format={fmt}")
    assert code == 0, err
    first = {"mermaid": "stateDiagram-v2", "dot": "digraph loop {", "json": "{"}[fmt]
    assert out.startswith(first)
    assert "verify" in out and "recover" in out


@pytest.mark.parametrize("fmt", ["svg", "png"])
def test_graph_renders_images(tmp_path: Path, fmt: str) -> None:
    out = tmp_path / f"g.{fmt}"
    code, _, err = esk("graph", f"graph.format={fmt}", f"graph.out={out}")
    assert code == 0, err
    head = out.read_bytes()[:8]
    assert head.startswith(b"\x89PNG") if fmt == "png" else b"<" in head


def test_run_writes_summary_config_and_traces(tmp_path: Path) -> None:
    code, out, err = esk("run", *TOY, "run.episodes=2", "seed=7", f"hydra.run.dir={tmp_path}")
    assert code == 0, err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["task"] == "toy_pick" and summary["success_rate"] == 1.0 and summary["complete"]
    assert [e["seed"] for e in summary["episodes"]] == [7, 8]
    for key in ("seed", "success", "env_steps", "decisions", "blocked", "chunks", "recoveries", "infra_failures", "wall_s"):
        assert key in summary["episodes"][0]
    assert (tmp_path / "config.yaml").exists()
    trace = read_trace(tmp_path / summary["episodes"][1]["trace"])
    assert trace.header.seed == 8 and trace.end.success is True
    # resumed: a rerun in the same dir runs nothing new
    code, out, _ = esk("run", *TOY, "run.episodes=3", "seed=7", f"hydra.run.dir={tmp_path}")
    assert code == 0 and out.count("(from a previous run)") == 2
    assert [e["seed"] for e in json.loads((tmp_path / "summary.json").read_text())["episodes"]] == [7, 8, 9]


def test_console_script_multirun(tmp_path: Path) -> None:
    """The installed `esk` script, a real process, a two-job sweep."""
    proc = subprocess.run(
        [ESK, "run", "-m", *TOY, "seed=0,1", f"hydra.sweep.dir={tmp_path}", "hydra/launcher=basic"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        stdin=subprocess.DEVNULL,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    summaries = sorted(tmp_path.rglob("summary.json"))
    assert len(summaries) == 2 and all(json.loads(p.read_text())["success_rate"] == 1.0 for p in summaries)


def test_console_script_exit_code_for_bad_config() -> None:
    proc = subprocess.run(
        [ESK, "check", "run.episodes=0"], capture_output=True, text=True, cwd=ROOT, stdin=subprocess.DEVNULL, timeout=120, check=False
    )
    assert (
        proc.returncode == 2
        and proc.stdout == ""
        and proc.stderr.strip() == "esk: config error: run.episodes: Input should be greater than 0 (got 0)"
    )


def test_submitit_launcher_runs_the_same_sweep(tmp_path: Path) -> None:
    """The Slurm launcher's local twin (hydra/launcher=submitit): each sweep point in its own process."""
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher")
    code, _, err = esk("run", "-m", *TOY, "seed=0,1", "hydra/launcher=submitit", f"hydra.sweep.dir={tmp_path}")
    assert code == 0, err
    summaries = sorted(tmp_path.rglob("summary.json"))
    assert [json.loads(p.read_text())["seed"] for p in summaries] == [0, 1]


def test_a_sweep_point_with_long_or_path_overrides_gets_one_short_dir(tmp_path: Path) -> None:
    """Many overrides (or a checkpoint path) made a sweep point's dir name one path component over 255 bytes: OSError."""
    from engine.app.rundir import MAX_DIRNAME, sweep_dirname

    strategies = "loop.skills.recover.params.strategies"
    many = [f"{strategies}.{code}=retry" for code in ("budget_exhausted", "no_progress", "chunk_rejected", "actor_unavailable", "default")]
    args = [
        ESK,
        "run",
        "-m",
        *TOY,
        "seed=0,1",
        *many,
        "loop.budgets.chunks_per_subgoal=5",
        f"hydra.sweep.dir={tmp_path}",
        "hydra/launcher=basic",
    ]
    for _ in range(2):  # the rerun finds the same dirs and runs nothing new
        run = subprocess.run(args, capture_output=True, text=True, cwd=ROOT, stdin=subprocess.DEVNULL, timeout=300, check=False)
        assert run.returncode == 0, run.stderr
    names = sorted(p.name for p in tmp_path.iterdir() if p.is_dir())
    assert len(names) == 2 and all(len(n.encode()) == MAX_DIRNAME for n in names), names
    assert all(len(json.loads((tmp_path / n / "summary.json").read_text())["episodes"]) == 1 for n in names)
    assert sweep_dirname("actor.checkpoint=/x/y,seed=1") == "actor.checkpoint=%2Fx%2Fy,seed=1" and sweep_dirname("seed=3") == "seed=3"
    long = ",".join(f"key{i}=value{i}" for i in range(40))
    assert sweep_dirname(long) == sweep_dirname(long) != sweep_dirname(long + "0") and len(sweep_dirname(long)) == MAX_DIRNAME
