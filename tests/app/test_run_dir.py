"""A run dir belongs to one config and one writer; resuming never drops an episode; a rejected run writes nothing."""

from __future__ import annotations

import json
from pathlib import Path

from engine.app.rundir import RunDir

TOY = ["+experiment=toy"]


def snapshot(root: Path) -> dict[str, bytes]:
    """Every file under ``root`` with its bytes."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def rows(root: Path) -> list[int]:
    return [e["episode"] for e in json.loads((root / "summary.json").read_text())["episodes"]]


def test_a_different_config_is_refused_and_nothing_is_overwritten(esk, tmp_path: Path) -> None:
    assert esk("run", *TOY, "run.episodes=2", f"hydra.run.dir={tmp_path}")[0] == 0
    before = snapshot(tmp_path)
    code, _, err = esk("run", *TOY, "run.episodes=2", "seed=5", f"hydra.run.dir={tmp_path}")
    assert code == 2
    chash = json.loads((tmp_path / "summary.json").read_text())["config_hash"]
    assert err.startswith(
        f"esk: config error: hydra.run.dir: {tmp_path} holds 2 episode(s) of another config (config hash {chash}; this one is "
    )
    assert (
        err.endswith("); choose a new hydra.run.dir, or rerun with that run's config (its config.yaml) to resume it\n")
        and err.count("\n") == 1
    )
    after = snapshot(tmp_path)
    after.pop("esk.log", None), before.pop("esk.log", None)  # the log is appended to, by design
    assert after == before  # .hydra/*.yaml, config.yaml, summary, rows and traces untouched


def test_a_rejected_run_overwrites_nothing(esk, tmp_path: Path) -> None:
    """Validation comes before any write: an invalid config leaves an earlier run's .hydra/*.yaml as they were."""
    assert esk("run", *TOY, f"hydra.run.dir={tmp_path}")[0] == 0
    before = snapshot(tmp_path)
    code, _, err = esk("run", *TOY, "run.episodes=0", f"hydra.run.dir={tmp_path}")
    assert code == 2 and err == "esk: config error: run.episodes: Input should be greater than 0 (got 0)\n"
    after = snapshot(tmp_path)
    after.pop("esk.log", None), before.pop("esk.log", None)
    assert after == before and ".hydra/config.yaml" in after


def test_resuming_with_fewer_episodes_drops_none(esk, tmp_path: Path) -> None:
    assert esk("run", *TOY, "run.episodes=3", f"hydra.run.dir={tmp_path}")[0] == 0
    code, out, _ = esk("run", *TOY, "run.episodes=1", f"hydra.run.dir={tmp_path}")
    assert code == 0 and out.count("(from a previous run)") == 1
    assert rows(tmp_path) == [0, 1, 2]
    assert len((tmp_path / "episodes.jsonl").read_text().splitlines()) == 1 + 3  # the config line + one row each


def test_resume_false_into_a_dir_with_episodes_is_refused(esk, tmp_path: Path) -> None:
    assert esk("run", *TOY, f"hydra.run.dir={tmp_path}")[0] == 0
    code, _, err = esk("run", *TOY, "run.resume=false", f"hydra.run.dir={tmp_path}")
    assert code == 2
    assert (
        err
        == f"esk: config error: run.resume: run.resume=false, but {tmp_path} already holds 1 finished episode(s); choose a new hydra.run.dir (nothing is overwritten)\n"
    )
    assert rows(tmp_path) == [0]


def test_a_second_writer_is_refused(esk, tmp_path: Path) -> None:
    holder = RunDir(tmp_path, "someone-else")
    holder.acquire(resume=True)
    try:
        code, _, err = esk("run", *TOY, f"hydra.run.dir={tmp_path}")
    finally:
        holder.release()
    import os

    assert code == 2
    assert (
        err
        == f"esk: config error: hydra.run.dir: {tmp_path} is being written by another esk process (pid {os.getpid()}); wait for it to finish, or choose another hydra.run.dir\n"
    )
    assert esk("run", *TOY, f"hydra.run.dir={tmp_path}")[0] == 0  # once the holder is gone


def test_rows_are_appended_as_episodes_finish(tmp_path: Path) -> None:
    """episodes.jsonl gains one flushed line per episode; a torn last line (a kill mid-write) is skipped on resume."""
    from engine.app.rundir import previous_episodes

    rd = RunDir(tmp_path, "h")
    assert rd.acquire(resume=True) == {}
    rd.start()
    rd.append({"episode": 0, "seed": 0})
    assert (tmp_path / "episodes.jsonl").read_text().splitlines()[1] == '{"episode": 0, "seed": 0}'  # before release
    rd.release()
    with (tmp_path / "episodes.jsonl").open("a") as f:
        f.write('{"episode": 1, "se')
    assert previous_episodes(tmp_path) == ("h", {0: {"episode": 0, "seed": 0}})


def test_oc_env_values_never_reach_the_outputs(esk, tmp_path: Path, monkeypatch) -> None:
    secret = "sk-test-5f2a9c0e7d1b"
    monkeypatch.setenv("ESK_TEST_API_KEY", secret)
    code, out, err = esk(
        "run",
        *TOY,
        "run.episodes=2",
        "+experiment.api_key=${oc.env:ESK_TEST_API_KEY}",
        "task.instruction=pick ${experiment.api_key}",
        f"hydra.run.dir={tmp_path}",
    )
    assert code == 0, err
    leaked = [name for name, data in snapshot(tmp_path).items() if secret.encode() in data]
    assert leaked == [] and secret not in out + err
    assert "api_key: <redacted>" in (tmp_path / "config.yaml").read_text()
    assert json.loads((tmp_path / "summary.json").read_text())["instruction"] == "pick <redacted>"
    header = json.loads((tmp_path / "traces" / "episode_0000.jsonl").read_text().splitlines()[0])
    assert header["instruction"] == "pick <redacted>"


def test_envs_stay_built_across_runs_of_a_process() -> None:
    """A sweep worker runs many jobs: the env of a task is built once per process (and a new task gets its own)."""
    from engine.app.runner import warm_env
    from tests.helpers import compose, validated

    pick, sort = (["+experiment=toy"], ["+experiment=toy", "task=toy_sort"])
    first = warm_env(validated(pick), compose(pick))
    assert warm_env(validated([*pick, "seed=9", "run.episodes=3"]), compose([*pick, "seed=9", "run.episodes=3"])) is first
    assert warm_env(validated(sort), compose(sort)) is not first
