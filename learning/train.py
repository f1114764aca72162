"""``esk train learner=actor data=DIR``: train a learned actor on a LeRobot dataset written by ``esk dataset build``.

Three kinds share one loop (:func:`fit`): the features actor (``learner=actor``, :func:`features_job`), the vision
actor (``learner=vision_actor``, :func:`learning.vision_train.vision_job`: camera image + proprioception + subgoal
text, no object poses) and the vision policy (``learner=vision_policy``, :mod:`learning.vision_policy`: a vision
actor's pose estimate read by a features head).

Seeded; a rich progress display; TensorBoard event files (``tb/``) and a PNG loss curve (``loss.png``);
checkpoints (``checkpoint/``: model.safetensors + config.json, atomic) every ``learner.checkpoint_every``
steps and at the end; rerun in the same dir (``hydra.run.dir=…`` or ``out=…``) to resume after a kill. The
eval split is held out by episode. Deploy with ``esk run actor=learned actor.checkpoint=DIR/checkpoint``.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import hydra
import numpy as np
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from engine import ConfigError
from engine.app.cli import CONFIG

TRAIN_CONFIG = {**CONFIG, "config_name": "train"}


def select_episodes(ds: Any, cfg: dict[str, Any]) -> np.ndarray:
    """Episode indices to learn from: successes only (by default), chosen tasks, at most N per task (first by seed).

    An episode a teacher labelled on a learner's states (DAgger) is kept whatever its outcome (``relabelled``,
    default true; false leaves those out): the teacher's chunks are right where the learner failed too.
    """
    ep = ds.episodes.to_pydict()
    teacher = ep.get("teacher") or [""] * len(ep["episode_index"])
    keep = []
    per_task: dict[str, int] = {}
    order = sorted(range(len(ep["episode_index"])), key=lambda i: (ep["task_name"][i], ep["seed"][i]))
    for i in order:
        if teacher[i] and not cfg.get("relabelled", True):
            continue
        if not teacher[i] and cfg.get("successes_only", True) and not ep["success"][i]:
            continue
        if cfg.get("tasks") and ep["task_name"][i] not in cfg["tasks"]:
            continue
        cap = cfg.get("episodes_per_task")
        if cap is not None and per_task.get(ep["task_name"][i], 0) >= cap:
            continue
        per_task[ep["task_name"][i]] = per_task.get(ep["task_name"][i], 0) + 1
        keep.append(ep["episode_index"][i])
    return np.array(sorted(keep), dtype=np.int64)


@dataclass
class Job:
    """What one actor kind hands the shared training loop: the model, its loss on a batch of rows, and what to save."""

    net: Any
    loss_on: Callable[[np.ndarray, bool], Any]  # (rows, train) -> scalar loss tensor
    train_rows: np.ndarray
    eval_rows: np.ndarray
    config: dict[str, Any]  # config.json (the checkpoint is self-describing)
    norm: dict[str, np.ndarray]  # tensors saved beside the weights (``norm.*``)
    resume_keys: tuple[str, ...]  # config fields a resumed run must share with the checkpoint
    eval_metrics: Callable[[np.ndarray], dict[str, float]] | None = None  # extra held-out figures (TensorBoard, metrics.json)
    train_tasks: np.ndarray | None = None  # each training row's task (:func:`row_tasks`), for ``learner.balance=task``


def split_episodes(ds: Any, learner: dict[str, Any], seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(train, eval) episode indices: the chosen episodes, an eval share held out by episode (seeded)."""
    chosen = select_episodes(ds, learner)
    if len(chosen) == 0:
        raise ConfigError("learner", "no episodes to learn from after filtering (successes_only, tasks, episodes_per_task)")
    perm = np.random.default_rng(seed).permutation(chosen)
    n_eval = max(1, round(len(chosen) * float(learner["eval_fraction"]))) if len(chosen) > 1 else 0
    return np.sort(perm[n_eval:]), np.sort(perm[:n_eval])


def row_tasks(ds: Any, episode: np.ndarray) -> np.ndarray:
    """The task of each row (an index into the dataset's sorted task names), from the rows' episode indices."""
    ep = ds.episodes.to_pydict()
    index = np.unique(np.asarray(ep["task_name"], dtype=str), return_inverse=True)[1]
    of = np.zeros(max(ep["episode_index"], default=-1) + 1, dtype=np.int64)
    of[np.asarray(ep["episode_index"], dtype=np.int64)] = index
    return of[np.asarray(episode, dtype=np.int64)]


def row_sampler(job: Job, learner: dict[str, Any]) -> Callable[[np.random.Generator, int], np.ndarray]:
    """How a batch of training rows is drawn: uniformly (``learner.balance`` null), or with ``task`` each task an
    equal share, its rows uniformly within it (a task of short episodes is otherwise a sliver of the samples)."""
    rows, balance = job.train_rows, learner.get("balance")
    if balance in (None, "none"):
        return lambda rng, n: rows[rng.integers(0, len(rows), size=n)]
    if balance != "task" or job.train_tasks is None:
        raise ConfigError("learner.balance", f"{balance!r}: null (uniform over frames) or task (each task an equal share)")
    counts = np.bincount(job.train_tasks)
    cdf = np.cumsum(1.0 / counts[job.train_tasks])
    cdf /= cdf[-1]
    return lambda rng, n: rows[np.minimum(np.searchsorted(cdf, rng.random(n), side="right"), len(rows) - 1)]


def vocabulary(ds: Any, names: Sequence[str] = ()) -> Any:
    """Words of the subgoal texts, task names and instructions of a dataset, and of ``names`` (the entities an
    entity-query perception is asked about: a zone no subgoal names is still asked for by its own words)."""
    from learning import features as F

    words = {w for t in [*ds.tasks, *names] for w in F.words(t)}
    for col in ("request.task", "request.instruction"):
        words |= {w for t in set(ds.frames.column(col).to_pylist()) for w in F.words(t)}
    return F.Vocab(sorted(words))


def base_config(
    kind: str, learner: dict[str, Any], ds: Any, data: str, seed: int, vocab: Any, train_eps: np.ndarray, eval_eps: np.ndarray
) -> dict[str, Any]:
    """The checkpoint config fields every actor kind shares."""
    from learning.model import MAX_WORDS

    return {
        "format": "embodiedskills.learned_actor",
        "version": 1,
        "kind": kind,
        "chunk": int(learner["chunk"]),
        "max_words": MAX_WORDS,
        "state_keys": list(ds.info.get("embodiedskills", {}).get("state_keys") or []),
        "vocab": vocab.tokens,
        "action_spec": ds.info.get("embodiedskills", {}).get("action_spec"),
        "dataset": str(data),
        "seed": seed,
        "train_episodes": len(train_eps),
        "eval_episodes": [int(e) for e in eval_eps],
        "tasks": sorted(set(ds.episodes.column("task_name").to_pylist())),
        "learner": learner,
    }


def features_job(learner: dict[str, Any], data: str, seed: int, log: Any) -> Job:
    """The features actor: request features (relative to the hand) + subgoal text → a chunk (masked L1), and with
    ``learner.waypoint`` a hand goal (L1 on normalized numbers, :mod:`learning.goal`)."""
    import torch

    from learning import features as F
    from learning.goal import GOAL_DIM, goal_frame
    from learning.goal import VERSION as GOAL_VERSION
    from learning.lerobot import open_dataset
    from learning.model import ActorNet
    from learning.samples import build_samples, chunk_labels

    ds = open_dataset(data)
    state_keys = list(ds.info.get("embodiedskills", {}).get("state_keys") or [])
    t0 = time.perf_counter()
    conditioning = str(learner.get("conditioning", "subgoal"))
    if conditioning not in ("subgoal", "task"):
        raise ConfigError("learner.conditioning", f"must be subgoal or task, got {conditioning!r}")
    vocab = vocabulary(ds)
    s = build_samples(ds, state_keys, vocab, conditioning)
    log(f"samples: {len(s.feats)} frames, {s.feats.shape[1]} features, {len(vocab.tokens)} words ({time.perf_counter() - t0:.1f}s)")
    train_eps, eval_eps = split_episodes(ds, learner, seed)
    train_rows = s.rows(train_eps)
    eval_rows = s.rows(eval_eps)
    f_mean = s.feats[train_rows].mean(0)
    f_std = np.maximum(s.feats[train_rows].std(0), 1e-3)
    a_mean = s.actions[train_rows].mean(0)
    a_std = np.maximum(s.actions[train_rows].std(0), 1e-3)
    feats = ((s.feats - f_mean) / f_std).astype(np.float32)
    actions = ((s.actions - a_mean) / a_std).astype(np.float32)
    H, D = int(learner["chunk"]), actions.shape[1]
    lookahead = int(learner.get("waypoint") or 0)
    frame = goal_frame(learner)

    def anchor_of(rows: np.ndarray) -> np.ndarray:
        return F.anchor_offset(s.feats[rows], frame)

    goals = goal_targets(ds, s.segment_end, train_rows, anchor_of, lookahead) if lookahead else None
    torch.manual_seed(seed)
    net = ActorNet(
        feats.shape[1],
        len(vocab.tokens),
        D,
        H,
        hidden=int(learner["hidden"]),
        layers=int(learner["layers"]),
        text_dim=int(learner["text_dim"]),
        goal=GOAL_DIM if lookahead else 0,
    )
    config = {
        **base_config("features", learner, ds, data, seed, vocab, train_eps, eval_eps),
        "conditioning": conditioning,
        "action_dim": D,
        "hidden": int(learner["hidden"]),
        "layers": int(learner["layers"]),
        "text_dim": int(learner["text_dim"]),
        "feat_dim": int(feats.shape[1]),
        "train_frames": len(train_rows),
        **({"waypoint": lookahead, "goal_version": GOAL_VERSION, "goal_frame": frame} if lookahead else {}),  # absent: no goal
    }
    feats_t = torch.from_numpy(feats)
    sub_t, task_t = torch.from_numpy(s.subgoal_ids), torch.from_numpy(s.task_ids)

    def loss_on(rows: np.ndarray, train: bool) -> torch.Tensor:
        labels, mask = chunk_labels(actions, s.segment_end, rows, H)
        r = torch.from_numpy(rows)
        chunk, goal = net.heads(feats_t[r], sub_t[r], task_t[r])
        loss = masked_l1(chunk, labels, mask)
        if goals is None:
            return loss
        return loss + goal_l1(goal, goals, rows, anchor_of(rows))

    norm = {"norm.f_mean": f_mean, "norm.f_std": f_std, "norm.a_mean": a_mean, "norm.a_std": a_std}
    if goals is not None:
        norm.update({"norm.g_mean": goals.mean, "norm.g_std": goals.std})
    resume_keys = ("feat_dim", "vocab", "dataset", "waypoint", "goal_frame")
    return Job(net, loss_on, train_rows, eval_rows, config, norm, resume_keys, train_tasks=row_tasks(ds, s.episode[train_rows]))


@dataclass
class Goals:
    """Hand-goal labels of ``learner.waypoint`` (:mod:`learning.goal`) and their normalization: ``labels(rows,
    anchor)``, ``anchor`` the rows' :func:`learning.features.anchor_offset` (of the features the net is given)."""

    labels: Callable[[np.ndarray, np.ndarray], np.ndarray]
    mean: np.ndarray
    std: np.ndarray


def goal_targets(
    ds: Any, segment_end: np.ndarray, train_rows: np.ndarray, anchor_of: Callable[[np.ndarray], np.ndarray], lookahead: int
) -> Goals:
    """The hand-goal labels of a dataset's frames, normalized over (a sample of) the training rows, whose anchors
    ``anchor_of(rows)`` gives."""
    from learning import goal as G
    from learning.lerobot import FEATURE_PREFIX

    try:
        hand = {k: ds.column(FEATURE_PREFIX + k) for k in (G.PINCH_POS, G.PINCH_RMAT, G.FINGER_POS)}
    except KeyError as e:
        raise ConfigError(
            "learner.waypoint", f"the dataset has no {e} reading to take hand goals from", hint="set learner.waypoint=0"
        ) from None

    def labels(rows: np.ndarray, anchor: np.ndarray) -> np.ndarray:
        return G.goal_labels(hand, segment_end, rows, lookahead, anchor)

    rows = train_rows[:: max(1, len(train_rows) // 200_000)]
    sample = labels(rows, anchor_of(rows))
    return Goals(labels, sample.mean(0), np.maximum(sample.std(0), 1e-3))


def goal_l1(goal: Any, goals: Goals, rows: np.ndarray, anchor: np.ndarray) -> Any:
    """Mean |predicted − labelled| hand goal of ``rows``, in normalized numbers."""
    import torch

    return (goal - torch.from_numpy((goals.labels(rows, anchor) - goals.mean) / goals.std)).abs().mean()


def masked_l1(pred: Any, labels: np.ndarray, mask: np.ndarray) -> Any:
    """Mean |pred − label| over the unmasked chunk steps (labels past the subgoal's end are masked)."""
    import torch

    m = torch.from_numpy(mask).unsqueeze(-1).float()
    return ((pred - torch.from_numpy(labels)).abs() * m).sum() / (m.sum() * pred.shape[-1]).clamp(min=1.0)


KINDS = ("features", "vision", "vision_policy")


def train(learner: dict[str, Any], data: str, out: Path, seed: int = 0, progress: bool | None = None, log: Any = print) -> dict[str, Any]:
    """Train (or resume) into ``out``; return the final metrics."""
    import torch

    kind = learner.get("kind", "features")
    if kind not in KINDS:
        raise ConfigError("learner.kind", f"unknown actor kind {kind!r}", hint=f"one of {', '.join(KINDS)}")
    t_start = time.perf_counter()
    torch.set_num_threads(int(learner.get("threads", 2)))
    if kind == "vision":
        from learning.vision_train import vision_job

        job = vision_job(learner, data, seed, log)
    elif kind == "vision_policy":
        from learning.vision_policy import vision_policy_job

        job = vision_policy_job(learner, data, seed, log)
    else:
        job = features_job(learner, data, seed, log)
    return fit(job, learner, out, seed, progress, log, t_start)


def fit(job: Job, learner: dict[str, Any], out: Path, seed: int, progress: bool | None, log: Any, t_start: float) -> dict[str, Any]:
    """The training loop every actor kind shares: AdamW + one-cycle, eval, atomic checkpoints, resume, curves."""
    import torch

    from learning import checkpoint as ck

    net, config, norm, train_rows, eval_rows = job.net, job.config, job.norm, job.train_rows, job.eval_rows
    steps = int(learner["steps"])
    opt = torch.optim.AdamW(net.parameters(), lr=float(learner["lr"]), weight_decay=float(learner["weight_decay"]))
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=float(learner["lr"]), total_steps=max(steps, 1), pct_start=0.1)
    ckpt_dir = out / "checkpoint"
    step, history = 0, {"step": [], "train": [], "eval_step": [], "eval": []}
    state = ck.load_train_state(ckpt_dir) if learner.get("resume", True) else None
    if state is not None:
        old = json.loads(str(state["config"]))
        other = ConfigError(
            str(ckpt_dir / ck.STATE),
            "dataset: the run dir holds a checkpoint of another dataset or model",
            hint="use a new out dir, or learner.resume=false to start over",
        )
        if any(old.get(k) != config.get(k) for k in job.resume_keys):
            raise other
        planned = int((old.get("learner") or {}).get("steps", steps))
        if steps > planned:  # the learning-rate schedule spans the planned steps: it can stop early, not stretch
            raise ConfigError(
                "learner.steps",
                f"the run in {out} was planned for {planned} steps, not {steps}",
                value=steps,
                hint=f"rerun with learner.steps={planned} (or fewer) to resume it, or train into a new out dir",
            )
        try:
            net.load_state_dict(state["net"])
        except RuntimeError:  # another architecture (learner.hidden, layers, chunk… changed since)
            raise other from None
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        torch.set_rng_state(state["torch_rng"])
        rng = np.random.default_rng(int(state["np_seed"]))
        step = int(state["step"])
        history = json.loads(str(state["history"]))
        log(f"resumed at step {step} from {ckpt_dir}")
    else:
        rng = np.random.default_rng(seed + 1)
    from torch.utils.tensorboard import SummaryWriter

    tb = SummaryWriter(str(out / "tb"))
    bs = int(learner["batch_size"])
    draw = row_sampler(job, learner)
    extra: dict[str, float] = {}

    def evaluate() -> float:
        if len(eval_rows) == 0:
            return float("nan")
        net.eval()
        with torch.no_grad():
            sub = eval_rows[:: max(1, len(eval_rows) // int(learner.get("eval_rows", 4096)))]
            value = float(job.loss_on(sub, False))
            if job.eval_metrics is not None:
                extra.update(job.eval_metrics(sub))
        net.train()
        return value

    def save_all() -> None:
        tensors = {f"net.{k}": v for k, v in net.state_dict().items()}
        tensors.update({k: torch.from_numpy(np.asarray(v, dtype=np.float32)) for k, v in norm.items()})
        ck.save(
            ckpt_dir,
            tensors,
            {**config, "step": step},
            {
                "net": net.state_dict(),
                "config": json.dumps(config),  # one self-consistent file to resume from
                "optimizer": opt.state_dict(),
                "scheduler": sched.state_dict(),
                "torch_rng": torch.get_rng_state(),
                "np_seed": int(rng.integers(2**31)),
                "step": step,
                "history": json.dumps(history),
            },
        )

    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    every, ck_every = int(learner["eval_every"]), int(learner["checkpoint_every"])
    bar = Progress(
        TextColumn("[bold]train[/] {task.fields[info]}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        disable=progress is False,
    )
    t_loop = time.perf_counter()
    start_step = step
    with bar:
        job_bar = bar.add_task("train", total=steps, completed=step, info="")
        running = []
        while step < steps:
            rows = draw(rng, bs)
            loss = job.loss_on(rows, True)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), 1.0)
            opt.step()
            sched.step()
            step += 1
            running.append(loss.item())
            if step % 50 == 0 or step == steps:
                value = float(np.mean(running))
                running = []
                history["step"].append(step)
                history["train"].append(value)
                tb.add_scalar("loss/train", value, step)
                tb.add_scalar("lr", sched.get_last_lr()[0], step)
                bar.update(job_bar, completed=step, info=f"loss {value:.4f}")
            if step % every == 0 or step == steps:
                value = evaluate()
                history["eval_step"].append(step)
                history["eval"].append(value)
                tb.add_scalar("loss/eval", value, step)
                for k, v in extra.items():
                    tb.add_scalar(f"eval/{k}", v, step)
                if progress is False:  # no live display: one line per eval
                    more = "".join(f", {k} {v:.3g}" for k, v in extra.items())
                    log(f"step {step}/{steps}: train {loss.item():.4f}, eval {value:.4f}{more}, {time.perf_counter() - t_loop:.0f}s")
            if step % ck_every == 0 or step == steps:
                save_all()
    tb.close()
    if start_step == steps and not (ckpt_dir / ck.MODEL).exists():
        save_all()
    train_s = time.perf_counter() - t_loop
    _plot(history, out / "loss.png")
    metrics = {
        "steps": step,
        "train_loss": history["train"][-1] if history["train"] else None,
        "eval_loss": history["eval"][-1] if history["eval"] else None,
        **{f"eval_{k}": v for k, v in extra.items()},
        "train_s_this_run": round(train_s, 1),
        "steps_this_run": step - start_step,
        "wall_s": round(time.perf_counter() - t_start, 1),
        "train_frames": len(train_rows),
        "eval_frames": len(eval_rows),
        "train_episodes": config["train_episodes"],
        "eval_episodes": len(config["eval_episodes"]),
        "parameters": sum(p.numel() for p in net.parameters()),
        "checkpoint": str(ckpt_dir),
    }
    tmp = out / "metrics.json.tmp"
    tmp.write_text(json.dumps(metrics, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, out / "metrics.json")
    log(f"trained {step} steps (loss {metrics['train_loss']}, eval {metrics['eval_loss']}) in {train_s:.0f}s → {ckpt_dir}")
    return metrics


def _plot(history: dict[str, list[float]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(history["step"], history["train"], label="train")
    ev = [(s, v) for s, v in zip(history["eval_step"], history["eval"]) if not math.isnan(v)]
    if ev:
        ax.plot(*zip(*ev), "o-", label="eval (held-out episodes)")
    ax.set_xlabel("step")
    ax.set_ylabel("masked L1 (normalized actions)")
    ax.set_yscale("log")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


@hydra.main(**TRAIN_CONFIG)
def train_app(cfg: DictConfig) -> float:
    """``esk train``."""
    c = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(c, dict)
    learner = c.get("learner") or {}
    if learner.get("name") in ("verifier", "scheduler", "planner"):  # the agentic layer's learners (learning/agentic/train.py)
        from learning.agentic.train import train_agentic

        out = Path(c.get("out") or HydraConfig.get().runtime.output_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "train_config.yaml").write_text(OmegaConf.to_yaml(cfg), encoding="utf-8")
        return train_agentic(c, out)
    if not c.get("data"):
        raise ConfigError("data", "no dataset given", hint="esk train learner=actor data=DIR (a dir written by `esk dataset build`)")
    if learner.get("name") != "actor":
        raise ConfigError("learner.name", f"unknown learner {learner.get('name')!r}", hint="learner=actor or learner=vision_actor")
    out = Path(c.get("out") or HydraConfig.get().runtime.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "train_config.yaml").write_text(OmegaConf.to_yaml(cfg), encoding="utf-8")
    print(f"esk train: learner {learner['name']} ({learner.get('kind')}) on {c['data']} → {out}", flush=True)
    metrics = train(
        learner, str(c["data"]), out, seed=int(c.get("seed", 0)), progress=c.get("progress"), log=lambda m: print(m, flush=True)
    )
    return float(metrics["eval_loss"] or 0.0)
