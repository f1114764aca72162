"""GRPO: group-normalized advantages, zero loss on decisions that are not the scheduler's own (a constructed batch),
and a tiny real run through the loop whose checkpoint loads back as `scheduler=learned`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from engine import ConfigError
from learning.agentic.grpo import Batch, decision_advantages, group_advantages, grpo_loss, train_grpo
from learning.agentic.nets import Classifier
from learning.agentic.train import train_scheduler
from learning.checkpoint import load as ck_load
from tests.agentic.conftest import DROP, TINY_SCHED, run_into


def _batch(n: int = 12, f: int = 6, labels: int = 4, seed: int = 0) -> Batch:
    rng = np.random.default_rng(seed)
    mask = rng.random((n, labels)) < 0.6
    mask[np.arange(n), 0] = True
    return Batch(
        x=rng.normal(size=(n, f)).astype(np.float32),
        mask=mask,
        action=np.zeros(n, dtype=np.int64),
        old_logp=np.full(n, -1.2, dtype=np.float32),
        adv=rng.normal(size=n).astype(np.float32),
        own=np.zeros(n, dtype=bool),
    )


def test_group_advantages_are_normalized_within_groups() -> None:
    returns = np.array([1.0, 0.0, 1.0, 0.0, -3.0, 5.0, 2.0, 2.0, 9.0])
    groups = np.array([0, 0, 0, 0, 1, 1, 1, 1, 1])
    valid = np.array([True, True, True, True, True, True, True, True, False])  # the last one had an infra failure
    adv = group_advantages(returns, groups, valid)
    for g in (0, 1):
        a = adv[(groups == g) & valid]
        assert abs(a.mean()) < 1e-9 and abs(a.std() - 1.0) < 1e-3
    assert adv[-1] == 0.0  # excluded: no advantage, and its return does not move the group's statistics
    np.testing.assert_allclose(adv[4:8], group_advantages(returns[4:8], groups[4:8], valid[4:8]))
    assert (group_advantages(np.ones(4), np.zeros(4, int), np.ones(4, bool)) == 0).all()  # equal returns: no signal


def test_loss_is_zero_on_decisions_that_are_not_the_schedulers() -> None:
    torch.manual_seed(0)
    net, ref = Classifier(6, 4, hidden=8), Classifier(6, 4, hidden=8)
    b = _batch()
    loss, stats = grpo_loss(net, ref, b, clip=0.2, kl=0.1, masked=True)
    loss.backward()
    assert loss.item() == 0.0 and stats["own"] == 0
    assert all(p.grad is None or float(p.grad.abs().max()) == 0.0 for p in net.parameters())
    # With some own rows, the loss depends on those rows only: changing the others' advantages changes nothing.
    b.own[:5] = True
    l1, _ = grpo_loss(net, ref, b, clip=0.2, kl=0.1, masked=True)
    b.adv[5:] = 100.0
    b.x[5:] += 3.0
    l2, _ = grpo_loss(net, ref, b, clip=0.2, kl=0.1, masked=True)
    assert l1.item() != 0.0 and abs(l1.item() - l2.item()) < 1e-7
    # The clipped objective: a positive advantage with the ratio far above 1 + clip gives no gradient.
    b2 = _batch(n=1)
    b2.own[:] = True
    b2.adv[:] = 1.0
    b2.old_logp[:] = -50.0
    net.zero_grad()
    l3, stats3 = grpo_loss(net, None, b2, clip=0.2, kl=0.0, masked=False)
    l3.backward()
    assert stats3["clipped"] == 1.0 and all(float(p.grad.abs().max()) == 0.0 for p in net.parameters() if p.grad is not None)


def test_grpo_runs_through_the_loop_and_loads_back(tmp_path: Path, toy_runs: dict[str, Path]) -> None:
    sft = tmp_path / "sft"
    train_scheduler({**TINY_SCHED, "steps": 20, "episodes": 1}, [str(toy_runs["clean"])], sft, seed=0, log=lambda _: None)
    learner = {
        **TINY_SCHED,
        "grpo": {
            "overrides": ["+experiment=toy", "loop.budgets.steps=80", DROP],
            "seeds": [1, 2],
            "groups": 2,
            "group_size": 3,
            "iterations": 1,
            "epochs": 1,
            "kl": 0.05,
            "mask": False,
            "eval_seeds": [100000],
            "eval_every": 1,
        },
    }
    m = train_grpo(learner, str(sft / "checkpoint"), tmp_path / "grpo", seed=0, log=lambda _: None)
    assert m["rollout_episodes"] == 6 and 0.0 <= m["success_masked"] <= 1.0
    assert (tmp_path / "grpo" / "curve.json").is_file()
    run_into(
        tmp_path / "run",
        [
            "+experiment=toy",
            "scheduler=learned",
            f"scheduler.checkpoint={tmp_path / 'grpo' / 'checkpoint'}",
            "run.episodes=1",
            "seed=100001",
        ],
    )


def test_blocked_decisions_get_their_own_penalty() -> None:
    adv = decision_advantages(np.array([0.5, 0.5, -1.0]), np.array([False, True, True]), 1.0)
    np.testing.assert_allclose(adv, [0.5, -0.5, -2.0])
    np.testing.assert_allclose(decision_advantages(np.array([0.3]), np.array([True]), 0.0), [0.3])


def test_grpo_resumes_after_a_kill(tmp_path: Path, toy_runs: dict[str, Path]) -> None:
    from learning import checkpoint as ck

    sft = tmp_path / "sft"
    train_scheduler({**TINY_SCHED, "steps": 20, "episodes": 1}, [str(toy_runs["clean"])], sft, seed=0, log=lambda _: None)
    grpo = {
        "overrides": ["+experiment=toy", "loop.budgets.steps=60", DROP],
        "seeds": [1, 2],
        "groups": 1,
        "group_size": 2,
        "iterations": 2,
        "epochs": 1,
        "kl": 0.05,
        "eval_seeds": [100000],
        "eval_every": 2,
    }
    learner = {**TINY_SCHED, "grpo": grpo}
    whole = train_grpo(learner, str(sft / "checkpoint"), tmp_path / "whole", seed=0, log=lambda _: None)

    class Killed(Exception):
        pass

    def kill_in_iteration_2(message: str) -> None:
        if message.startswith("iteration 2: rollouts"):
            raise Killed  # after iteration 2's rollouts and update, before its checkpoint

    with pytest.raises(Killed):
        train_grpo(learner, str(sft / "checkpoint"), tmp_path / "killed", seed=0, log=kill_in_iteration_2)
    assert ck.load_train_state(tmp_path / "killed" / "checkpoint")["iteration"] == 1
    said: list[str] = []
    resumed = train_grpo(learner, str(sft / "checkpoint"), tmp_path / "killed", seed=0, log=said.append)
    assert any(m.startswith("resumed after iteration 1") for m in said)
    assert resumed["rollout_episodes"] == whole["rollout_episodes"] == 4
    a, _ = ck.load(tmp_path / "whole" / "checkpoint")
    b, _ = ck.load(tmp_path / "killed" / "checkpoint")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)  # the weights of the uninterrupted run
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]
    curve = lambda d: strip(json.loads((tmp_path / d / "curve.json").read_text()))
    assert curve("killed") == curve("whole") and [r["iteration"] for r in curve("whole")] == [0, 2]
    with pytest.raises(ConfigError, match="another init, seed or settings"):
        train_grpo({**learner, "grpo": {**grpo, "lr": 0.5}}, str(sft / "checkpoint"), tmp_path / "killed", seed=0, log=lambda _: None)


def test_grpo_trains_the_sequence_scheduler(tmp_path: Path, toy_runs: dict[str, Path]) -> None:
    sft = tmp_path / "sft"
    tiny = {**TINY_SCHED, "model": "gru", "emb": 8, "hidden": 16, "steps": 10, "episodes": 1}
    train_scheduler(tiny, [str(toy_runs["clean"])], sft, seed=0, log=lambda _: None)
    grpo = {"overrides": ["+experiment=toy", "loop.budgets.steps=60"], "seeds": [1], "groups": 1, "group_size": 2, "iterations": 1}
    m = train_grpo(
        {**tiny, "grpo": {**grpo, "epochs": 1, "eval_seeds": [100000], "eval_every": 1}},
        str(sft / "checkpoint"),
        tmp_path / "g",
        log=lambda _: None,
    )
    assert m["rollout_episodes"] == 2
    a, _ = ck_load(sft / "checkpoint")
    b, cfg = ck_load(tmp_path / "g" / "checkpoint")
    assert cfg["model"] == "gru" and cfg["algo"] == "grpo" and any(not torch.equal(a[k], b[k]) for k in a)  # the update moved it


def test_grpo_on_worker_processes_gives_the_serial_run(tmp_path: Path, toy_runs: dict[str, Path]) -> None:
    sft = tmp_path / "sft"
    train_scheduler({**TINY_SCHED, "steps": 20, "episodes": 1}, [str(toy_runs["clean"])], sft, seed=0, log=lambda _: None)
    grpo = {
        "overrides": ["+experiment=toy", "loop.budgets.steps=60", DROP],
        "seeds": [1, 2, 3],
        "groups": 2,
        "group_size": 3,
        "iterations": 2,
        "epochs": 1,
        "kl": 0.05,
        "eval_seeds": [100000, 100001],
        "eval_every": 1,
    }
    for workers in (1, 2):
        train_grpo(
            {**TINY_SCHED, "grpo": {**grpo, "workers": workers}}, str(sft / "checkpoint"), tmp_path / f"w{workers}", log=lambda _: None
        )
    read = lambda d, f: json.loads((tmp_path / d / f).read_text())
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]
    assert read("w1", "rollouts.json") == read("w2", "rollouts.json") and len(read("w1", "rollouts.json")) == 2
    assert strip(read("w1", "curve.json")) == strip(read("w2", "curve.json"))
    a, _ = ck_load(tmp_path / "w1" / "checkpoint")
    b, _ = ck_load(tmp_path / "w2" / "checkpoint")
    s, _ = ck_load(sft / "checkpoint")
    assert all(torch.equal(a[k], b[k]) for k in a) and any(not torch.equal(a[k], s[k]) for k in a)  # same update, and one


@pytest.mark.parametrize("workers", [0, -2, 1.5, "two", True])
def test_a_bad_worker_count_names_the_key(workers: object, tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as e:
        train_grpo({**TINY_SCHED, "grpo": {"workers": workers}}, str(tmp_path / "none"), tmp_path / "g", log=lambda _: None)
    assert str(e.value) == (
        f"learner.grpo.workers: {workers!r} is not a number of rollout worker processes; "
        "use 1 (serial, in this process), N > 1 worker processes, or -1 for every core"
    )
