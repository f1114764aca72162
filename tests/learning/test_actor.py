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


def test_flow_loss_is_zero_for_the_exact_velocity_and_ignores_masked_steps() -> None:
    """Flow matching: the head is scored on ``chunk - noise`` at the interpolated point, masked steps excluded."""
    import torch

    from learning.model import FlowHead

    head = FlowHead(cond_dim=4, out_dim=6, hidden=8, layers=1, steps=4)
    target, noise, t = torch.randn(3, 6), torch.randn(3, 6), torch.rand(3, 1)
    seen = {}

    def exact(h: Any, x: Any, tt: Any) -> Any:
        seen["x"] = x
        return target - noise

    head.velocity = exact  # type: ignore[method-assign]
    mask = torch.ones(3, 6)
    assert float(head.loss(torch.zeros(3, 4), target, mask, noise, t)) == 0.0
    torch.testing.assert_close(seen["x"], (1 - t) * noise + t * target)
    head.velocity = lambda h, x, tt: exact(h, x, tt) + torch.cat([torch.zeros(3, 3), torch.full((3, 3), 5.0)], 1)  # type: ignore[method-assign]
    assert float(head.loss(torch.zeros(3, 4), target, mask, noise, t)) == 12.5  # 25 on half the entries
    mask[:, 3:] = 0.0  # the wrong steps are masked: no error left
    assert float(head.loss(torch.zeros(3, 4), target, mask, noise, t)) == 0.0


def test_the_medoid_is_one_of_the_answers_not_their_average() -> None:
    from learning.actor import medoid

    two_modes = np.array([0.0, 0.1, 10.0, 0.06]).reshape(4, 1, 1) * np.ones((4, 2, 3))
    assert medoid(two_modes) in (1, 3)  # a chunk in the middle of the larger mode, not the mean 2.5 nor the outlier
    assert medoid(np.ones((1, 2, 3))) == 0


def test_masked_steps_hold_the_segment_last_label() -> None:
    from learning.train import held_past_end

    labels = np.arange(2 * 4 * 3, dtype=np.float32).reshape(2, 4, 3)
    mask = np.array([[True, True, False, False], [True, True, True, True]])
    held = held_past_end(labels, mask)
    np.testing.assert_array_equal(held[0], labels[0, [0, 1, 1, 1]])  # every action dimension held
    np.testing.assert_array_equal(held[1], labels[1])


def test_a_flow_head_actor_samples_reproducibly_per_episode(dataset: Path, tmp_path: Path, tiny: dict[str, Any], run_esk: Any) -> None:
    """``learner.head=flow``: the checkpoint records it; the loaded actor integrates the flow from noise drawn from
    the episode's seed (the same seed, the same chunk), ``noise=0`` is deterministic, and it runs in the loop."""
    from engine.types import ActRequest, Plan
    from learning.actor import LearnedActor
    from learning.lerobot import open_dataset
    from learning.train import train

    train({**tiny, "steps": 5, "head": "flow", "flow_steps": 3}, str(dataset), tmp_path / "t", progress=False, log=lambda m: None)
    actor = LearnedActor.load(tmp_path / "t" / "checkpoint")
    assert actor.config["head"] == "flow" and actor.net.flow is not None and actor.net.flow.steps == 3
    row = open_dataset(dataset).frames.slice(0, 1).to_pylist()[0]
    obs = {
        k[len("observation.features.") :]: np.asarray(v) for k, v in row.items() if k.startswith("observation.features.") and v is not None
    }
    plan = Plan.from_texts(json.loads(row["request.plan"]))
    request = ActRequest(
        instruction="lift the brick",
        observation=obs,
        horizon=16,
        plan=plan.subgoals,
        task="lift_brick",
        subgoal=plan.subgoals[0],
        subgoal_index=0,
    )
    actor.reset(7)
    a = actor.act(request)
    b = actor.act(request)
    actor.reset(7)
    assert a.shape == (16, 9) and np.array_equal(actor.act(request), a) and not np.array_equal(a, b)
    actor.noise = 0.0
    np.testing.assert_array_equal(actor.act(request), actor.act(request))
    actor.noise, actor.samples = 1.0, 5
    actor.reset(7)
    c = actor.act(request)
    actor.reset(7)
    assert c.shape == (16, 9) and np.array_equal(actor.act(request), c)
    proc = run_esk(
        "run",
        "task=lift_brick",
        "actor=learned",
        f"actor.checkpoint={tmp_path / 't' / 'checkpoint'}",
        "actor.noise=0.5",
        "run.episodes=1",
        "loop.budgets.steps=30",
        f"hydra.run.dir={tmp_path / 'run'}",
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert (tmp_path / "run" / "summary.json").exists()


def test_a_bad_head_is_a_config_error(dataset: Path, tmp_path: Path, tiny: dict[str, Any]) -> None:
    from engine import ConfigError
    from learning.train import train

    with pytest.raises(ConfigError, match=r"learner\.head"):
        train({**tiny, "steps": 1, "head": "diffusion"}, str(dataset), tmp_path / "t", progress=False, log=lambda m: None)
