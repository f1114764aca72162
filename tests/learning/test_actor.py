"""Training and deployment: collect → build → train → load → an episode with actor=learned; checkpoints round-trip,
pickles are refused, a killed training run resumes."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch


def test_train_writes_checkpoint_tensorboard_and_loss_curve(trained: Path) -> None:
    cfg = json.loads((trained / "checkpoint" / "config.json").read_text())
    assert cfg["step"] == 30 and cfg["format"] == "embodiedskills.learned_actor" and cfg["eval_episodes"]  # one of two episodes held out
    assert (trained / "loss.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert list((trained / "tb").glob("events.out.tfevents.*"))
    metrics = json.loads((trained / "metrics.json").read_text())
    assert metrics["train_episodes"] == 1 and metrics["eval_episodes"] == 1 and np.isfinite(metrics["eval_loss"])


def test_esk_run_actor_learned_runs_an_episode_without_privileged_state(trained: Path, tmp_path: Path, run_esk: Any) -> None:
    proc = run_esk(
        "run",
        "actor=learned",
        f"actor.checkpoint={trained / 'checkpoint'}",
        "run.episodes=1",
        "seed=100000",
        f"hydra.run.dir={tmp_path / 'run'}",
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["actor"] == "learned" and summary["episodes"][0]["chunks"] >= 1 and summary["episodes"][0]["env_steps"] > 0
    from engine import read_trace
    from engine.runtime.events import ArtifactWritten

    trace = read_trace(tmp_path / "run" / summary["episodes"][0]["trace"])
    chunks = [trace.value(e) for e in trace.of_type(ArtifactWritten) if e.kind == "action_chunk"]
    assert chunks and all(np.asarray(c["actions"]).shape[1] == 9 for c in chunks)


def test_learned_actor_never_gets_world(trained: Path, monkeypatch: pytest.MonkeyPatch, collect_run: Any, tmp_path: Path) -> None:
    from learning.actor import LearnedActor

    seen: list[Any] = []
    original = LearnedActor.act

    def spy(self: Any, request: Any) -> Any:
        seen.append(request)
        return original(self, request)

    monkeypatch.setattr(LearnedActor, "act", spy)
    collect_run(
        tmp_path / "r", ["task=lift_brick", "run.episodes=1", "seed=100001", "actor=learned", f"actor.checkpoint={trained / 'checkpoint'}"]
    )
    assert seen and all(r.world is None for r in seen) and LearnedActor.needs_world is False
    assert all(r.action_spec is not None and r.task == "lift_brick" and r.subgoal_index >= 0 for r in seen)


def test_checkpoint_round_trip_and_pickles_are_refused(trained: Path, tmp_path: Path) -> None:
    from engine import ConfigError
    from engine.types import ActRequest, Plan
    from learning import checkpoint as ck
    from learning.actor import LearnedActor

    tensors, cfg = ck.load(trained / "checkpoint")
    ck.save(tmp_path / "copy", tensors, {k: v for k, v in cfg.items() if k != "sha256"})
    a, b = LearnedActor.load(trained / "checkpoint"), LearnedActor.load(tmp_path / "copy")
    plan = Plan.from_texts(["approach brick", "lift brick"])
    obs = {k: np.zeros(3) for k in ("jaco_arm/jaco_hand/pinch_site_pos", "brick/position")}
    obs.update({k: np.zeros(8 if "joints_pos" in k else 6) for k in a.state_keys if k not in obs})
    shapes = {
        "jaco_arm/joints_pos": 12,
        "jaco_arm/jaco_hand/joints_pos": 3,
        "jaco_arm/jaco_hand/joints_vel": 3,
        "jaco_arm/jaco_hand/pinch_site_rmat": 9,
    }
    obs.update({k: np.zeros(n) for k, n in shapes.items()})
    req = ActRequest("lift the brick", plan.subgoals[0], obs, 16, plan=plan.subgoals, subgoal_index=0, task="lift_brick")
    np.testing.assert_array_equal(a.act(req), b.act(req))
    # a pickle, whatever its name, is never unpickled
    pickled = tmp_path / "model.pt"
    torch.save({"net.head.weight": torch.zeros(1)}, pickled)
    with pytest.raises(ConfigError, match="pickle"):
        ck.load(pickled)
    fake = tmp_path / "fake"
    fake.mkdir()
    torch.save({"x": torch.zeros(1)}, fake / "model.safetensors")
    (fake / "config.json").write_text(json.dumps({"format": "embodiedskills.learned_actor"}))
    with pytest.raises(ConfigError, match="pickle"):
        ck.load(fake)
    # a torn pair (config from another write) is detected
    cfg2 = json.loads((tmp_path / "copy" / "config.json").read_text())
    cfg2["sha256"] = "0" * 64
    (tmp_path / "copy" / "config.json").write_text(json.dumps(cfg2))
    with pytest.raises(ConfigError, match="sha256"):
        ck.load(tmp_path / "copy")


def test_training_resumes_after_a_kill(dataset: Path, tmp_path: Path) -> None:
    """SIGKILL the trainer once its first checkpoint is on disk; the rerun continues from it and finishes."""
    out = tmp_path / "train"
    args = [
        f"data={dataset}",
        f"out={out}",
        "progress=false",
        "learner.steps=100000",
        "learner.checkpoint_every=5",
        "learner.hidden=32",
        "learner.layers=1",
        "learner.text_dim=8",
        "learner.eval_every=5",
        "learner.batch_size=32",
        "learner.successes_only=false",
    ]
    proc = subprocess.Popen(
        [sys.executable, "-c", "from engine.app.cli import main; main()", "train", *args], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    state = out / "checkpoint" / "train_state.pt"
    deadline = time.monotonic() + 240
    while not state.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert state.exists(), "the trainer wrote no checkpoint before it was killed"
    killed_at = int(torch.load(state, weights_only=True)["step"])
    assert 5 <= killed_at < 100000
    from learning.train import train

    lines: list[str] = []
    learner = {
        "name": "actor",
        "kind": "features",
        "steps": killed_at + 10,
        "batch_size": 32,
        "lr": 1e-3,
        "weight_decay": 1e-4,
        "hidden": 32,
        "layers": 1,
        "text_dim": 8,
        "chunk": 16,
        "eval_fraction": 0.05,
        "eval_every": 5,
        "checkpoint_every": 5,
        "threads": 1,
        "successes_only": False,
        "tasks": None,
        "episodes_per_task": None,
        "resume": True,
    }
    metrics = train(learner, str(dataset), out, seed=0, progress=False, log=lines.append)
    assert any(f"resumed at step {killed_at}" in line for line in lines), lines
    assert metrics["steps"] == killed_at + 10 and metrics["steps_this_run"] == 10


def test_a_whole_task_actor_never_reads_the_subgoal(dataset: Path, tmp_path: Path, tiny: dict[str, Any]) -> None:
    """The w/o Subtask ablation's actor: trained on the instruction only, and blind to which subgoal is active."""
    from engine.types import ActRequest, Plan
    from learning.actor import LearnedActor
    from learning.lerobot import open_dataset
    from learning.train import train

    train({**tiny, "steps": 5, "conditioning": "task"}, str(dataset), tmp_path / "t", progress=False, log=lambda m: None)
    actor = LearnedActor.load(tmp_path / "t" / "checkpoint")
    ds = open_dataset(dataset)
    row = ds.frames.slice(0, 1).to_pylist()[0]
    obs = {
        k[len("observation.features.") :]: np.asarray(v) for k, v in row.items() if k.startswith("observation.features.") and v is not None
    }
    plan = Plan.from_texts(json.loads(row["request.plan"]))
    base = {"instruction": "lift the brick", "observation": obs, "horizon": 16, "plan": plan.subgoals, "task": "lift_brick"}
    a = actor.act(ActRequest(subgoal=None, subgoal_index=-1, **base))
    b = actor.act(ActRequest(subgoal=plan.subgoals[2], subgoal_index=2, chunks_on_subgoal=3, **base))
    np.testing.assert_array_equal(a, b)


def test_resuming_into_a_run_of_another_model_is_a_config_error(dataset: Path, tmp_path: Path, tiny: dict[str, Any]) -> None:
    """A rerun in the same dir resumes; with another architecture it refuses, naming the state file (no traceback)."""
    from engine import ConfigError
    from learning.train import train

    out = tmp_path / "t"
    train({**tiny, "steps": 4, "checkpoint_every": 2}, str(dataset), out, progress=False, log=lambda m: None)
    with pytest.raises(ConfigError, match="another dataset or model") as err:
        train({**tiny, "steps": 4, "hidden": 32}, str(dataset), out, progress=False, log=lambda m: None)
    assert "checkpoint" in str(err.value)
    with pytest.raises(ConfigError, match=r"learner\.steps.*planned for 4 steps, not 8"):  # a one-cycle schedule cannot be stretched
        train({**tiny, "steps": 8}, str(dataset), out, progress=False, log=lambda m: None)
    metrics = train({**tiny, "steps": 4}, str(dataset), out, progress=False, log=lambda m: None)  # the same model resumes
    assert metrics["steps"] == 4 and metrics["steps_this_run"] == 0


def test_balance_task_gives_each_task_an_equal_share_of_the_batches(dataset: Path, tmp_path: Path, tiny: dict[str, Any]) -> None:
    """learner.balance=task: a task of short episodes gets as many samples as one of long episodes; null draws the
    frames uniformly; anything else is refused, naming the key. A features actor trains with it."""
    from engine import ConfigError
    from learning.lerobot import open_dataset
    from learning.train import Job, row_sampler, row_tasks, train

    rows = np.arange(1000)
    tasks = (rows >= 900).astype(np.int64)  # task 1: a tenth of the frames
    job = Job(None, lambda r, t: None, rows, rows[:0], {}, {}, (), train_tasks=tasks)
    rng = np.random.default_rng(0)
    balanced = row_sampler(job, {"balance": "task"})(rng, 20000)
    uniform = row_sampler(job, {"balance": None})(rng, 20000)
    assert abs((balanced >= 900).mean() - 0.5) < 0.02 and abs((uniform >= 900).mean() - 0.1) < 0.01
    assert len(np.unique(balanced[balanced < 900])) > 850  # within a task, every row is drawn
    with pytest.raises(ConfigError, match="learner.balance"):
        row_sampler(job, {"balance": "episode"})
    ds = open_dataset(dataset)
    episode = ds.frames.column("episode_index").to_numpy()
    assert (row_tasks(ds, episode) == 0).all()  # one task (lift_brick)
    metrics = train({**tiny, "steps": 3, "balance": "task"}, str(dataset), tmp_path / "t", progress=False, log=lambda m: None)
    assert np.isfinite(metrics["eval_loss"])
