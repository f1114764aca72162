"""Tiny end-to-end runs of the learned verifier and scheduler: train a few steps, load back into the real loop, finish
an episode; masking leaves only admissible decisions; unmasked proposals the guards refuse are blocked; clear errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from engine import ConfigError, build_loop, compose, validate_config
from learning.agentic.deploy import LearnedScheduler, LearnedVerifier
from learning.agentic.grpo import BlockCounter
from learning.agentic.train import train_scheduler, train_verifier
from tests.agentic.conftest import DROP, TINY_SCHED, TINY_VERIFIER, esk


@pytest.fixture(scope="module")
def sched_ckpt(toy_runs: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sched")
    m = train_scheduler(dict(TINY_SCHED), [str(toy_runs[k]) for k in ("clean", "drop", "nan", "random")], out, seed=0, log=lambda _: None)
    assert m["negatives"] > 0 and m["negative_codes"]  # blocked decisions of the random scheduler are in the loss
    assert m["train_decisions"] > 0 and m["eval_decisions"] > 0
    return out / "checkpoint"


def _loop(overrides: list[str], scheduler: object) -> tuple[Any, object]:
    v = validate_config(compose(overrides))
    loop, _ = build_loop(v)
    loop.scheduler = scheduler
    return loop, v


def test_masked_scheduler_proposes_only_admissible(sched_ckpt: Path) -> None:
    v = validate_config(compose(["+experiment=toy", DROP]))
    sched = LearnedScheduler.load(sched_ckpt, v.compiled, mask=True, sample=True, seed=1)
    loop, _ = _loop(["+experiment=toy", DROP, "loop.budgets.steps=150"], sched)
    for seed in (100000, 100001):
        counter = BlockCounter()
        loop.run_episode(seed, observers=[counter])
        assert sched.steps
        assert all(p.mask[p.action] for p in sched.steps)  # even sampling stays inside the admissible set
        assert "not_admissible" not in counter.codes


def test_unmasked_scheduler_is_caught_by_the_guards(tmp_path: Path, toy_runs: dict[str, Path]) -> None:
    # An untrained net proposes freely: the guards block what is not admissible, the episode ends without a crash.
    train_scheduler({**TINY_SCHED, "steps": 1}, [str(toy_runs["clean"])], tmp_path, seed=3, log=lambda _: None)
    v = validate_config(compose(["+experiment=toy"]))
    sched = LearnedScheduler.load(tmp_path / "checkpoint", v.compiled, mask=False, sample=True, seed=5)
    loop, _ = _loop(["+experiment=toy", "loop.budgets.steps=60"], sched)
    counter = BlockCounter()
    result = loop.run_episode(100002, observers=[counter])
    invalid = [p for p in sched.steps if not p.mask[p.action]]
    assert invalid and len(counter.blocked_steps) >= len(invalid)
    assert result.reason in ("budget:steps", "finish", "abort", "time")


def test_learned_scheduler_and_verifier_through_the_cli(sched_ckpt: Path, toy_runs: dict[str, Path], tmp_path: Path) -> None:
    ver = tmp_path / "ver"
    proc = esk(
        "train", "learner=verifier", f"data=[{toy_runs['clean']},{toy_runs['drop']}]", f"out={ver}", "learner.steps=60", "learner.hidden=32"
    )
    assert proc.returncode == 0, proc.stderr[-1500:]
    metrics = json.loads((ver / "metrics.json").read_text())
    assert metrics["eval_accuracy"] is not None and set(metrics["classes"]) >= {"done", "continue"}
    run = tmp_path / "run"
    proc = esk(
        "run",
        "+experiment=toy",
        "scheduler=learned",
        f"scheduler.checkpoint={sched_ckpt}",
        "verifier=learned",
        f"verifier.checkpoint={ver / 'checkpoint'}",
        "run.episodes=2",
        "seed=100000",
        f"hydra.run.dir={run}",
        "run.progress=false",
    )
    assert proc.returncode in (0, 1), proc.stderr[-1500:]
    summary = json.loads((run / "summary.json").read_text())
    assert len(summary["episodes"]) == 2 and all(e["env_steps"] > 0 for e in summary["episodes"])


def test_learned_verifier_reads_only_its_request(toy_runs: dict[str, Path], tmp_path: Path) -> None:
    train_verifier(dict(TINY_VERIFIER), [str(toy_runs["clean"]), str(toy_runs["drop"])], tmp_path, seed=0, log=lambda _: None)
    ver = LearnedVerifier.load(tmp_path / "checkpoint")
    assert ver.needs_world is False
    from learning.agentic.samples import verifier_samples

    s = verifier_samples(min((toy_runs["drop"] / "traces").glob("*.jsonl")))[0]
    x, ids = ver.inputs(s.observation, s.subgoal, s.plan, s.subgoal_index, s.chunks_on_subgoal)
    assert x.shape == (1, ver.config["feat_dim"]) and np.isfinite(x).all() and ids.shape == (1, 8)


def test_clear_errors(tmp_path: Path, sched_ckpt: Path) -> None:
    proc = esk("train", "learner=scheduler", "algo=grpo")
    assert proc.returncode == 2 and "init" in proc.stderr and "Traceback" not in proc.stderr
    from learning.agentic.train import train_agentic

    with pytest.raises(ConfigError, match="no run dirs"):
        train_agentic({"learner": {"name": "scheduler"}}, tmp_path)
    bad = tmp_path / "ckpt"
    bad.mkdir()
    (bad / "model.safetensors").write_bytes(b"\x80\x04garbage")
    (bad / "config.json").write_text(json.dumps({"format": "embodiedskills.learned_scheduler"}))
    v = validate_config(compose(["+experiment=toy"]))
    with pytest.raises(ConfigError, match="pickle"):
        LearnedScheduler.load(bad, v.compiled)
    with pytest.raises(ConfigError, match="format"):
        LearnedVerifier.load(sched_ckpt)
    with pytest.raises(ConfigError, match="no such checkpoint"):
        LearnedVerifier.load(tmp_path / "missing")
    proc = esk("run", "+experiment=toy", "scheduler=learned", f"scheduler.checkpoint={bad}")
    assert proc.returncode == 2 and "pickle" in proc.stderr and "Traceback" not in proc.stderr


def test_sequence_scheduler_over_psi_tokens(toy_runs: dict[str, Path], tmp_path: Path) -> None:
    from learning.agentic.encode import PsiTokens
    from learning.agentic.samples import scheduler_samples

    runs = [str(toy_runs[k]) for k in ("clean", "drop", "random")]
    m = train_scheduler({**TINY_SCHED, "model": "gru", "emb": 8, "hidden": 16, "steps": 30}, runs, tmp_path, seed=0, log=lambda _: None)
    assert m["eval"] and m["negatives"] > 0
    v = validate_config(compose(["+experiment=toy", DROP]))
    sched = LearnedScheduler.load(tmp_path / "checkpoint", v.compiled, mask=True, sample=True, seed=2)
    assert isinstance(sched.encoder, PsiTokens)
    # Ψ's tokens name what Ψ holds: the phase, the admissible set, the last decisions and their outcomes
    s = next(x for x in scheduler_samples(min((toy_runs["drop"] / "traces").glob("*.jsonl")), v.compiled) if x.context.get("history"))
    toks = sched.encoder.tokens(s.context)
    assert f"phase:{s.context['phase']}" in toks and {f"adm:{a}" for a in s.admissible} <= set(toks)
    assert toks[:2] == [f"hist:{s.context['history'][0]['decision']}", f"out:{s.context['history'][0]['outcome'].split(':')[0]}"]
    ids = sched.encoder(s.context)
    assert (ids[: len(toks)] > 1).all() and (ids[len(toks) :] == 0).all()  # every token known, padded at the end
    loop, _ = _loop(["+experiment=toy", DROP, "loop.budgets.steps=150"], sched)
    counter = BlockCounter()
    loop.run_episode(100000, observers=[counter])
    assert sched.steps and all(p.mask[p.action] for p in sched.steps) and "not_admissible" not in counter.codes
    with pytest.raises(ConfigError, match="learner.model"):
        train_scheduler({**TINY_SCHED, "model": "lstm"}, runs, tmp_path / "bad", seed=0, log=lambda _: None)
