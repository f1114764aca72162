"""GRPO for the scheduler (paper §4.3): ``esk train learner=scheduler algo=grpo init=CHECKPOINT``.

Each iteration takes ``groups`` task conditions (training seeds), runs ``group_size`` = M rollouts of each through
the normal loop (same config, same seed: the env and the frozen actor are deterministic, the scheduler samples),
and scores every episode: ``R = success − blocked_penalty · (share of decisions the guards blocked) − step_penalty ·
(decisions)`` (the blocked decisions counted as a fraction of the episode's decisions (bounded, so that ending
an episode early never pays better than failing slowly); each blocked decision's advantage is further lowered by
``blocked_advantage``. An episode that ended in an infrastructure failure is excluded (no return, no gradient). Advantages
are the returns normalized within their group, ``(R − mean) / (std + ε)``; the loss is PPO's clipped objective on
the scheduler's own decisions only (``own`` masks the rest; every episode weighs the same), plus ``β · KL(π ‖ π_SFT)`` (the k3 estimator) to the
initial SFT model. Only the scheduler's weights change: actor and verifier are whatever the rollout config names,
and are frozen. Closed-loop success and the invalid-decision rate on evaluation seeds (100000+) are logged every
``eval_every`` iterations (``curve.json``, TensorBoard); checkpoints as for SFT.

Resumable: after every iteration the checkpoint dir gets the weights and ``train_state.pt`` (weights, optimizer,
iteration, rollout count, curve and per-iteration history; loaded with ``weights_only=True``). A rerun into the same
``out`` (``learner.resume``, true by default) continues after the last finished iteration; rollout samplers are
seeded from (seed, iteration, group, rollout), so a killed and resumed run gives the weights of an uninterrupted one.
The rerun must have the same init and GRPO settings (``iterations`` and ``eval_every`` may grow, ``workers`` may change).

``workers`` > 1 runs the rollouts and evaluation episodes on that many worker processes
(:mod:`learning.agentic.grpo_pool`, joblib's loky backend) with the same seeds: the run is the serial one.
"""

from __future__ import annotations

import copy
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from engine import ConfigError
from learning.agentic.grpo_pool import Job, RolloutPool, run_jobs, worker_count

EPS = 1e-6


@dataclass
class Batch:
    """Decisions of a set of rollouts: inputs, admissible masks, chosen labels, their old log-probs, advantages, ownership."""

    x: np.ndarray  # (N, F) float32 features, or (N, T) int64 tokens
    mask: np.ndarray  # (N, L) bool
    action: np.ndarray  # (N,) int64
    old_logp: np.ndarray  # (N,) float32
    adv: np.ndarray  # (N,) float32
    own: np.ndarray  # (N,) bool: the scheduler's own decision (the only rows the loss sees)
    weight: np.ndarray | None = None  # (N,) per-row weight (1 / the episode's decisions: every episode counts once)


def _rows(x: np.ndarray) -> np.ndarray:
    """Model inputs as the net takes them: float32 feature rows, or int64 token rows (the sequence scheduler)."""
    return x.astype(np.int64) if np.issubdtype(x.dtype, np.integer) else x.astype(np.float32)


def group_advantages(returns: np.ndarray, groups: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Per-episode advantages: returns normalized within their group over the valid episodes; 0 for invalid ones."""
    adv = np.zeros(len(returns), dtype=np.float64)
    for g in np.unique(groups):
        idx = np.flatnonzero((groups == g) & valid)
        if len(idx) < 2:
            continue
        r = returns[idx]
        adv[idx] = (r - r.mean()) / (r.std() + EPS)
    return adv


def decision_advantages(episode_adv: np.ndarray, blocked: np.ndarray, penalty: float) -> np.ndarray:
    """Each decision's advantage: its episode's group-normalized advantage, minus ``penalty`` for a decision the
    guards blocked (an explicit per-decision penalty: credit for an invalid proposal goes to that proposal)."""
    return (np.asarray(episode_adv, dtype=np.float64) - penalty * np.asarray(blocked, dtype=np.float64)).astype(np.float32)


def grpo_loss(net: Any, ref: Any, batch: Batch, *, clip: float, kl: float, masked: bool) -> tuple[Any, dict[str, float]]:
    """Clipped surrogate (+ β KL to ``ref``) averaged over the batch's own decisions; exactly 0 when there are none."""
    import torch

    from learning.agentic.nets import masked_logits

    x = torch.from_numpy(batch.x)
    m = torch.from_numpy(batch.mask)
    a = torch.from_numpy(batch.action)[:, None]
    logits = net(x)
    if masked:
        logits = masked_logits(logits, m)
    logp = torch.log_softmax(logits, 1).gather(1, a).squeeze(1)
    ratio = torch.exp(logp - torch.from_numpy(batch.old_logp))
    adv = torch.from_numpy(batch.adv)
    surrogate = torch.minimum(ratio * adv, ratio.clamp(1 - clip, 1 + clip) * adv)
    per_row = -surrogate
    k3 = torch.zeros_like(per_row)
    if kl > 0 and ref is not None:
        with torch.no_grad():
            rl = ref(x)
            if masked:
                rl = masked_logits(rl, m)
            ref_logp = torch.log_softmax(rl, 1).gather(1, a).squeeze(1)
        d = ref_logp - logp
        k3 = torch.exp(d) - d - 1
        per_row = per_row + kl * k3
    own = torch.from_numpy(batch.own).float()
    if batch.weight is not None:
        own = own * torch.from_numpy(np.asarray(batch.weight, dtype=np.float32))
    n = own.sum()
    loss = (per_row * own).sum() / n.clamp(min=1.0)
    with torch.no_grad():
        stats = {
            "own": float(n),
            "kl": float((k3 * own).sum() / n.clamp(min=1.0)),
            "clipped": float((((ratio - 1).abs() > clip).float() * own).sum() / n.clamp(min=1.0)),
        }
    return loss, stats


class BlockCounter:
    """An observer counting the scheduler's blocked decisions (R_act's chunk blocks are not the scheduler's)."""

    def __init__(self) -> None:
        self.blocked_steps: set[int] = set()
        self.codes: dict[str, int] = {}

    def on_event(self, ev: Any) -> None:
        """Count a DecisionBlocked event that is not a chunk's."""
        from engine.runtime.events import DecisionBlocked

        if isinstance(ev, DecisionBlocked) and not ev.code.startswith("chunk_"):
            self.blocked_steps.add(ev.step)
            self.codes[ev.code] = self.codes.get(ev.code, 0) + 1


@dataclass
class Rollout:
    """One episode of the learned scheduler: its proposals, outcome and score."""

    seed: int
    success: bool
    infra: bool
    decisions: int
    blocked: int
    codes: dict[str, int]
    proposals: list[Any]
    env_steps: int
    blocked_steps: frozenset[int] = frozenset()


def compose_rollout(overrides: list[str]) -> dict[str, Any]:
    """The rollout config composed as ``esk run`` composes it (inside a running Hydra app: its initialized context)."""
    from hydra.core.global_hydra import GlobalHydra

    if not GlobalHydra.instance().is_initialized():
        from engine import compose

        return compose(overrides)
    from hydra import compose as hydra_compose
    from omegaconf import OmegaConf

    return OmegaConf.to_container(hydra_compose("config", overrides=overrides), resolve=True)  # type: ignore[return-value]


class Rollouts:
    """The rollout loop: the config's env, actor, verifier and planner (frozen) with a given learned scheduler.

    Composed from ``overrides`` (or given the composed ``config``) and validated at once; the loop and its env are
    built on the first episode (a run whose rollouts go to worker processes never builds one here)."""

    def __init__(self, overrides: list[str] | None = None, *, config: dict[str, Any] | None = None) -> None:
        from engine import validate_config

        try:
            self.config = config if config is not None else compose_rollout(list(overrides or []))
            self.v = validate_config(self.config)
        except ConfigError:
            raise
        except Exception as e:  # noqa: BLE001 - a Hydra composition error names the override
            raise ConfigError("learner.grpo.overrides", f"cannot compose the rollout config ({str(e).splitlines()[0][:120]})") from None
        self.loop: Any = None
        self.components: Any = None

    def run(self, scheduler: Any, seed: int, episode: int = 0) -> Rollout:
        """One episode from ``seed`` with ``scheduler``."""
        if self.loop is None:
            from engine import build_loop

            self.loop, self.components = build_loop(self.v)
        counter = BlockCounter()
        self.loop.scheduler = scheduler
        result = self.loop.run_episode(seed, episode=episode, observers=[counter])
        summary = result.to_summary()
        infra = result.reason == "infra" or bool(summary.get("infra_failures"))
        return Rollout(
            seed,
            bool(result.success),
            infra,
            len(scheduler.steps),
            len(counter.blocked_steps),
            counter.codes,
            list(scheduler.steps),
            int(result.env_steps),
            frozenset(counter.blocked_steps),
        )

    def close(self) -> None:
        """Release the env (if one was built)."""
        if self.components is not None:
            self.components.env.close()


EVAL_SAMPLER = 7  # the evaluation sampler's seed: the same draws for every model


def eval_jobs(seeds: list[int], mask: bool, sample: bool, temperature: float = 1.0) -> list[Job]:
    """The evaluation episodes over ``seeds`` (episode i of seed i's position, the evaluation sampler)."""
    return [Job(s, i, EVAL_SAMPLER, mask, sample, temperature) for i, s in enumerate(seeds)]


def evaluate(rollouts: Rollouts, scheduler: Any, seeds: list[int], sample: bool = False) -> dict[str, float]:
    """Closed-loop success, invalid-decision rate (blocked / decisions) and mean decisions over ``seeds``, greedy or
    sampled (the sampler reseeded per episode from the episode seed: the same draws for every model)."""
    old_seed = scheduler.seed
    try:
        rs = run_jobs(rollouts, lambda _: scheduler, eval_jobs(seeds, scheduler.mask, sample))
    finally:
        scheduler.seed = old_seed
    return summarize(rs)


def summarize(rs: list[Rollout]) -> dict[str, float]:
    """Success, invalid-decision rate, mean decisions and the episode count of a set of evaluation rollouts."""
    dec = sum(r.decisions for r in rs)
    return {
        "success": float(np.mean([r.success for r in rs])),
        "invalid_rate": sum(r.blocked for r in rs) / max(dec, 1),
        "decisions": dec / max(len(rs), 1),
        "episodes": len(rs),
    }


def train_grpo(learner: dict[str, Any], init: str, out: Path, seed: int = 0, log: Any = print) -> dict[str, Any]:
    """GRPO from the SFT checkpoint ``init`` into ``out``; returns the last evaluation."""
    import torch
    from torch.utils.tensorboard import SummaryWriter

    from learning import checkpoint as ck
    from learning.agentic.deploy import SCHEDULER_FORMAT, LearnedScheduler, build_net, load_checkpoint

    g = dict(learner.get("grpo") or {})
    workers = worker_count(g.get("workers", 1))
    torch.set_num_threads(int(learner.get("threads", 1)))
    torch.manual_seed(seed)
    tensors, config = load_checkpoint(init, "init", SCHEDULER_FORMAT)
    net = build_net(config, tensors, init)
    ref = copy.deepcopy(net).eval()
    for p in ref.parameters():
        p.requires_grad_(False)
    net.train()
    rollouts = Rollouts(list(g.get("overrides") or []))
    try:
        here = LearnedScheduler.load(init, rollouts.v.compiled)  # checks the checkpoint fits the rollout loop
    except ConfigError:
        rollouts.close()
        raise
    masked, temperature = bool(g.get("mask", False)), float(g.get("temperature", 1.0))
    policy = LearnedScheduler(net, config, rollouts.v.compiled, mask=masked, sample=True, temperature=temperature, seed=seed)
    greedy = {m: LearnedScheduler(net, config, rollouts.v.compiled, mask=m, sample=False, seed=seed) for m in (False, True)}
    policy_seed = policy.seed
    del here
    opt = torch.optim.AdamW(net.parameters(), lr=float(g.get("lr", 1e-3)), weight_decay=0.0)
    seeds = [int(s) for s in g.get("seeds", [0, 1, 2, 3])]
    if any(s >= 100000 for s in seeds):
        raise ConfigError("learner.grpo.seeds", "training seeds must be below 100000 (evaluation seeds are 100000+)")
    eval_seeds = [int(s) for s in g.get("eval_seeds", [100000 + i for i in range(8)])]
    G, M, iters = int(g.get("groups", 4)), int(g.get("group_size", 8)), int(g.get("iterations", 20))
    clip, beta = float(g.get("clip", 0.2)), float(g.get("kl", 0.0))
    bp, sp = float(g.get("blocked_penalty", 0.5)), float(g.get("step_penalty", 0.0))
    bap = float(g.get("blocked_advantage", 1.0))
    tb = SummaryWriter(str(out / "tb"))
    curve: list[dict[str, Any]] = []
    history: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    episodes, start = 0, 0
    identity = json.dumps(
        {"init": str(init), "seed": seed, "grpo": {k: v for k, v in g.items() if k not in ("iterations", "eval_every", "workers")}}
    )
    state = ck.load_train_state(out / "checkpoint") if learner.get("resume", True) else None
    if state is not None:
        if str(state.get("identity")) != identity:
            rollouts.close()
            raise ConfigError(
                str(out / "checkpoint" / ck.STATE),
                "the run dir holds a GRPO run with another init, seed or settings",
                hint="use a new out dir, or learner.resume=false",
            )
        net.load_state_dict(state["net"])
        opt.load_state_dict(state["optimizer"])
        start, episodes = int(state["iteration"]), int(state["episodes"])
        curve, history = json.loads(str(state["curve"])), json.loads(str(state["history"]))
        t0 -= float(state["wall_s"])
        log(f"resumed after iteration {start} ({episodes} rollout episodes) from {out / 'checkpoint'}")

    pool = RolloutPool(rollouts.config, config, workers) if workers > 1 else None

    def roll(jobs: list[Job]) -> list[Rollout]:
        """The jobs' rollouts with the current weights: on the pool, or here (the policy, or a greedy scheduler)."""
        if pool is not None:
            return pool.run(net, jobs)
        return run_jobs(rollouts, lambda job: policy if job.sample else greedy[job.mask], jobs)

    def log_eval(it: int) -> dict[str, Any]:
        net.eval()
        row: dict[str, Any] = {"iteration": it, "episodes": episodes, "wall_s": round(time.perf_counter() - t0, 1)}
        modes = (("unmasked", False, False, 1.0), ("masked", True, False, 1.0), ("sampled", masked, True, temperature))
        rs = roll([j for _, m, sample, t in modes for j in eval_jobs(eval_seeds, m, sample, t)])
        n = len(eval_seeds)
        for i, (key, *_) in enumerate(modes):
            e = summarize(rs[i * n : (i + 1) * n])
            row[f"success_{key}"], row[f"invalid_{key}"], row[f"decisions_{key}"] = e["success"], e["invalid_rate"], e["decisions"]
            tb.add_scalar(f"eval/success_{key}", e["success"], it)
            tb.add_scalar(f"eval/invalid_{key}", e["invalid_rate"], it)
        net.train()
        policy.sample, policy.seed = True, policy_seed
        curve.append(row)
        tmp = out / "curve.json.tmp"
        tmp.write_text(json.dumps(curve, indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, out / "curve.json")
        log(f"iteration {it}: {row}")
        return row

    def write_rollouts() -> None:
        tmp = out / "rollouts.json.tmp"
        tmp.write_text(json.dumps(history, indent=2) + "\n", encoding="utf-8")
        os.replace(tmp, out / "rollouts.json")

    def save(it: int) -> None:
        tensors_out = {f"net.{k}": v for k, v in net.state_dict().items()}
        ck.save(
            out / "checkpoint",
            tensors_out,
            {**config, "algo": "grpo", "init": str(init), "iterations": it, "evaluated": len(curve) and curve[-1]["iteration"], "grpo": g},
            {
                "net": net.state_dict(),
                "optimizer": opt.state_dict(),
                "identity": identity,
                "iteration": it,
                "episodes": episodes,
                "curve": json.dumps(curve),
                "history": json.dumps(history),
                "wall_s": time.perf_counter() - t0,
            },
        )

    try:
        if not curve:
            log_eval(0)
        for it in range(start + 1, iters + 1):
            cond = [seeds[((it - 1) * G + j) % len(seeds)] for j in range(G)]
            rows: list[tuple[Any, int]] = []
            blocked_rows: list[bool] = []
            returns, groups, valid = [], [], []
            succ, blocked, dec = [], 0, 0
            net.eval()
            # a different sampler per rollout, seeded from (seed, iteration, group, rollout)
            jobs = [
                Job(s, k, seed * 1000003 + it * 1009 + gi * 101 + k, masked, True, temperature)
                for gi, s in enumerate(cond)
                for k in range(M)
            ]
            for ep, r in enumerate(roll(jobs)):
                episodes += 1
                returns.append(float(r.success) - bp * r.blocked / max(r.decisions, 1) - sp * r.decisions)
                groups.append(ep // M)
                valid.append(not r.infra)
                succ.append(r.success)
                blocked += r.blocked
                dec += r.decisions
                rows.extend((p, ep) for p in r.proposals)
                blocked_rows.extend(p.step in r.blocked_steps for p in r.proposals)
            net.train()
            n_rows = np.bincount([e for _, e in rows], minlength=len(returns)).clip(min=1)
            adv_ep = group_advantages(np.asarray(returns), np.asarray(groups), np.asarray(valid, dtype=bool))
            batch = Batch(
                x=_rows(np.stack([p.x for p, _ in rows])),
                mask=np.stack([p.mask for p, _ in rows]),
                action=np.array([p.action for p, _ in rows], dtype=np.int64),
                old_logp=np.array([p.logp for p, _ in rows], dtype=np.float32),
                adv=decision_advantages(adv_ep[[e for _, e in rows]], np.asarray(blocked_rows, dtype=bool), bap),
                own=np.array([valid[e] for _, e in rows], dtype=bool),
                weight=np.array([1.0 / n_rows[e] for _, e in rows], dtype=np.float32),
            )
            stats: dict[str, float] = {}
            for _ in range(int(g.get("epochs", 2))):
                loss, stats = grpo_loss(net, ref, batch, clip=clip, kl=beta, masked=masked)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
                opt.step()
            tb.add_scalar("rollout/success", float(np.mean(succ)), it)
            tb.add_scalar("rollout/invalid_rate", blocked / max(dec, 1), it)
            tb.add_scalar("rollout/return", float(np.mean(returns)), it)
            tb.add_scalar("loss/grpo", loss.item(), it)
            tb.add_scalar("loss/kl", stats.get("kl", 0.0), it)
            history.append(
                {
                    "iteration": it,
                    "episodes": episodes,
                    "success": float(np.mean(succ)),
                    "invalid_rate": blocked / max(dec, 1),
                    "return": float(np.mean(returns)),
                    "kl": stats.get("kl", 0.0),
                }
            )
            write_rollouts()
            log(
                f"iteration {it}: rollouts success {np.mean(succ):.2f}, invalid {blocked / max(dec, 1):.3f}, return {np.mean(returns):.3f}, loss {loss.item():.4f}, kl {stats.get('kl', 0):.4f}"
            )
            if it % int(g.get("eval_every", 5)) == 0 or it == iters:
                log_eval(it)
            save(it)
    finally:
        tb.close()
        rollouts.close()
        if pool is not None:
            pool.close()
    metrics = {
        **curve[-1],
        "train_s": round(time.perf_counter() - t0, 1),
        "rollout_episodes": episodes,
        "checkpoint": str(out / "checkpoint"),
        "success": curve[-1]["success_masked"],
    }
    tmp = out / "metrics.json.tmp"
    tmp.write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, out / "metrics.json")
    return metrics
