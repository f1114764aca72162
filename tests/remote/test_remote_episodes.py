"""Whole episodes with ``actor=openpi``: against ``esk serve`` (a real subprocess) the outcome equals the
in-process actor's on the same seeds; against a server that dies, stalls or talks nonsense every episode
still ends, with the cause recorded, nothing executed from a bad reply, and the next episode runs."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from engine.runtime.events import ChunkExecuted, DecisionBlocked, FailureRecorded, ModelCalled
from tests.helpers import esk
from tests.remote.conftest import ESK, FAST, TOY, Served, events, run, toy_server


@pytest.fixture
def served(request: pytest.FixtureRequest, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Served]:
    monkeypatch.chdir(tmp_path)
    server = Served(*request.param)
    yield server
    if server.proc.poll() is None:
        server.proc.kill()
        server.proc.wait()


def rows(summary: dict[str, Any]) -> list[tuple[Any, ...]]:
    return [(e["seed"], e["success"], e["env_steps"], e["chunks"]) for e in summary["episodes"]]


@pytest.mark.parametrize(
    ("served", "base"),
    [(("actor=expert", "task=lift_brick"), ["task=lift_brick", "seed=100000"]), ((*TOY,), [*TOY, "seed=100000"])],
    indirect=["served"],
    ids=["lift_brick", "toy_pick"],
)
def test_an_episode_through_esk_serve_ends_as_in_process(served: Served, base: list[str], tmp_path: Path) -> None:
    remote = run(
        [*base, "run.episodes=2", "actor=openpi", f"actor.port={served.port}", f"actor.horizon={8 if 'env=toy' in base else 16}"],
        tmp_path / "remote",
    )
    local = run([*base, "run.episodes=2"], tmp_path / "local")
    assert rows(remote) == rows(local)
    assert remote["successes"] == 2 and remote["infra_failures"] == 0
    calls = [e for e in events(tmp_path / "remote") if isinstance(e, ModelCalled)]
    assert calls and all(c.component == "actor" and c.error is None for c in calls)
    assert sum("request_id" in c.request for c in calls) == remote["episodes"][0]["chunks"]  # one call per chunk
    code, out = served.stop()
    assert code == 0 and "stopped after" in out and "Traceback" not in out


@pytest.mark.parametrize("served", [TOY], indirect=True)
def test_a_server_killed_mid_episode_ends_that_episode_and_the_next_runs(served: Served, tmp_path: Path) -> None:
    class KillOnFirstChunk:
        def on_event(self, event: Any) -> None:
            if isinstance(event, ChunkExecuted) and served.proc.poll() is None:
                served.proc.kill()
                served.proc.wait()

    t0 = time.perf_counter()
    summary = run(
        [*TOY, *FAST, "run.episodes=2", "actor=openpi", f"actor.port={served.port}", "actor.horizon=8"], tmp_path, (KillOnFirstChunk(),)
    )
    assert time.perf_counter() - t0 < 30
    first, second = summary["episodes"]
    assert first["chunks"] == 1 and second["chunks"] == 0 and not first["success"] and not second["success"]
    assert first["infra_failures"] > 0 and second["infra_failures"] > 0
    evs = events(tmp_path)
    failures = [e for e in evs if isinstance(e, FailureRecorded) and e.infra]
    last_chunk = max(i for i, e in enumerate(evs) if isinstance(e, ChunkExecuted))
    assert failures[0].code == "actor_unavailable" and evs.index(failures[0]) > last_chunk  # nothing ran after it
    causes = {e.error for e in evs[last_chunk:] if isinstance(e, ModelCalled)}  # the preflight's reconnect says why
    assert causes & {"remote_closed", "remote_unreachable"}


@pytest.mark.parametrize(
    ("fault", "code"),
    [
        ("slow", "remote_timeout"),
        ("garbage", "remote_protocol"),
        ("drop", "remote_closed"),
        ("error", "remote_error"),
        ("wrong_dim", "chunk_schema"),
    ],
)
def test_a_misbehaving_server_is_recorded_nothing_executes_and_the_next_episode_runs(fault: str, code: str, tmp_path: Path) -> None:
    with toy_server(fault, delay=0.5) as server:
        overrides = [
            *TOY,
            *FAST,
            "run.episodes=2",
            "actor=openpi",
            f"actor.port={server.port}",
            "actor.horizon=8",
            "loop.budgets.recoveries=1",
        ]
        summary = run([*overrides, "actor.retries=0"] if fault == "slow" else overrides, tmp_path)
    assert [e["chunks"] for e in summary["episodes"]] == [0, 0]
    assert not any(e["success"] for e in summary["episodes"])
    for episode in (0, 1):
        evs = events(tmp_path, episode)
        if code.startswith("chunk_"):  # a reply that arrives but does not fit: R_act blocks it
            assert {e.code for e in evs if isinstance(e, DecisionBlocked)} == {code}
        else:
            causes = {e.evidence.get("cause") for e in evs if isinstance(e, FailureRecorded) and e.infra}
            assert code in causes
            assert any(isinstance(e, ModelCalled) and e.error == code for e in evs)
        assert not any(isinstance(e, ChunkExecuted) for e in evs)


@pytest.mark.parametrize("loop", ["default", "compact"])
def test_every_shipped_loop_ends_an_episode_whose_server_is_gone(loop: str, tmp_path: Path) -> None:
    with toy_server("slow", delay=0.5) as server:
        t0 = time.perf_counter()
        summary = run([*TOY, *FAST, f"loop={loop}", "actor=openpi", f"actor.port={server.port}", "actor.retries=0"], tmp_path)
    row = summary["episodes"][0]
    assert row["chunks"] == 0 and row["reason"] in ("abort", "infra") and row["infra_by_code"].get("actor_unavailable", 0) >= 1
    assert time.perf_counter() - t0 < 15 and row["decisions"] < 60  # ended by the failure mapping, not by the step budget


def test_esk_run_against_nothing_ends_cleanly(tmp_path: Path) -> None:
    with toy_server() as server:
        port = server.port
    out = tmp_path / "run"
    proc = subprocess.run(
        [*ESK, "run", *TOY, *FAST, "run.episodes=2", "actor=openpi", f"actor.port={port}", f"hydra.run.dir={out}"],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout
    import json

    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["episodes"]) == 2 and summary["infra_failures"] >= 2 and summary["successes"] == 0


@pytest.mark.parametrize(
    ("overrides", "says"),
    [
        (["actor=openpi"], "esk: config error: actor.name: actor 'openpi' is a client of a policy server; serve one of ours"),
        (
            ["serve.api_key_env=ESK_NO_SUCH_VARIABLE"],
            "esk: config error: serve.api_key_env: environment variable 'ESK_NO_SUCH_VARIABLE' is not set",
        ),
        (["serve.port=70000"], "esk: config error: serve.port: Input should be less than or equal to 65535 (got 70000)"),
        (["serve.hots=0.0.0.0"], "esk: config error: serve.hots: unknown key; did you mean 'host'?"),
    ],
)
def test_esk_serve_bad_input_is_one_line_and_exit_2(overrides: list[str], says: str, tmp_path: Path) -> None:
    code, _, err = esk("serve", *TOY, *overrides, f"hydra.run.dir={tmp_path}", "hydra/job_logging=none", "hydra/hydra_logging=none")
    assert code == 2
    assert err.startswith(says) and err.count("\n") == 1 and "Traceback" not in err, err
