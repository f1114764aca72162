"""``esk train learner=verifier|scheduler data=RUN_DIR[,RUN_DIR…]``: supervised training from traces.

- **verifier**: every verifier call of the traces (:func:`~learning.agentic.samples.verifier_samples`) → the verdict
  class it got (``done``, ``continue`` or a failure code), cross-entropy with class weights;
- **scheduler**: every proposal of the *teacher* schedulers (``learner.teachers``, the rule scheduler by default)
  → the decision label, trained **unmasked** (logits over all the loop's decisions), plus an unlikelihood term
  ``-log(1 - p(d))`` on decisions the guards blocked (negatives with their codes, from any scheduler's traces).

The eval split is held out by episode (trace). Reuses the actor trainer's helpers: checkpoints (safetensors +
config.json, atomic; ``train_state.pt`` loaded with ``weights_only=True`` to resume), TensorBoard (``tb/``) and the
loss PNG. ``algo=grpo init=CHECKPOINT`` hands over to :mod:`learning.agentic.grpo`.
"""

from __future__ import annotations

import json
import os
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from engine import ConfigError
from learning.agentic.deploy import SCHEDULER_FORMAT, VERIFIER_FORMAT, build_net
from learning.agentic.encode import PsiEncoder, PsiTokens, VerifierEncoder
from learning.agentic.samples import SchedulerSample, VerifierSample, samples_from_runs


def data_dirs(data: Any) -> list[str]:
    """``data`` as a list of run dirs (a list, or one string with commas)."""
    if isinstance(data, list | tuple):
        return [str(d) for d in data]
    return [d for d in str(data).split(",") if d]


def split_episodes(episodes: list[str], fraction: float, seed: int) -> tuple[set[str], set[str]]:
    """(train, eval) sets of episode ids, held out by episode."""
    uniq = sorted(set(episodes))
    rng = np.random.default_rng(seed)
    perm = [uniq[i] for i in rng.permutation(len(uniq))]
    n_eval = max(1, round(len(uniq) * fraction)) if len(uniq) > 1 and fraction > 0 else 0
    return set(perm[n_eval:]), set(perm[:n_eval])


class Fit:
    """One supervised run: net, AdamW, resume, TensorBoard, periodic eval and atomic checkpoints."""

    def __init__(
        self, net: Any, learner: dict[str, Any], out: Path, config: dict[str, Any], norm: dict[str, np.ndarray], seed: int, log: Any
    ) -> None:
        import torch

        from learning import checkpoint as ck

        self.net, self.learner, self.out, self.config, self.norm, self.log = net, learner, out, config, norm, log
        self.ck_dir = out / "checkpoint"
        self.steps = int(learner["steps"])
        self.opt = torch.optim.AdamW(net.parameters(), lr=float(learner["lr"]), weight_decay=float(learner["weight_decay"]))
        self.step = 0
        self.history: dict[str, list[float]] = {"step": [], "train": [], "eval_step": [], "eval": []}
        self.rng = np.random.default_rng(seed + 1)
        state = ck.load_train_state(self.ck_dir) if learner.get("resume", True) else None
        if state is not None:
            old = json.loads(str(state["config"]))
            if old.get("feat_dim") != config["feat_dim"] or old.get("classes") != config["classes"] or old.get("data") != config["data"]:
                raise ConfigError(
                    str(self.ck_dir / ck.STATE),
                    "data: the run dir holds a checkpoint of other data or another model",
                    hint="use a new out dir, or learner.resume=false",
                )
            net.load_state_dict(state["net"])
            self.opt.load_state_dict(state["optimizer"])
            torch.set_rng_state(state["torch_rng"])
            self.rng = np.random.default_rng(int(state["np_seed"]))
            self.step = int(state["step"])
            self.history = json.loads(str(state["history"]))
            log(f"resumed at step {self.step} from {self.ck_dir}")

    def save(self) -> None:
        """Weights + norm (safetensors), config.json, then the training state."""
        import torch

        from learning import checkpoint as ck

        tensors = {f"net.{k}": v for k, v in self.net.state_dict().items()}
        tensors.update({f"norm.{k}": torch.from_numpy(np.asarray(v, dtype=np.float32)) for k, v in self.norm.items()})
        ck.save(
            self.ck_dir,
            tensors,
            {**self.config, "step": self.step},
            {
                "net": self.net.state_dict(),
                "config": json.dumps(self.config),
                "optimizer": self.opt.state_dict(),
                "torch_rng": torch.get_rng_state(),
                "np_seed": int(self.rng.integers(2**31)),
                "step": self.step,
                "history": json.dumps(self.history),
            },
        )

    def run(self, n_train: int, loss_on: Any, evaluate: Any) -> float:
        """Train to ``learner.steps`` (minibatches of row indices into the train set); return the training seconds."""
        import torch
        from torch.utils.tensorboard import SummaryWriter

        from learning.train import _plot

        tb = SummaryWriter(str(self.out / "tb"))
        bs, every, ck_every = int(self.learner["batch_size"]), int(self.learner["eval_every"]), int(self.learner["checkpoint_every"])
        t0 = time.perf_counter()
        running: list[float] = []
        start = self.step
        while self.step < self.steps:
            rows = self.rng.integers(0, n_train, size=min(bs, max(n_train, 1)))
            loss = loss_on(rows)
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(self.net.parameters(), 1.0)
            self.opt.step()
            self.step += 1
            running.append(loss.item())
            if self.step % 25 == 0 or self.step == self.steps:
                self.history["step"].append(self.step)
                self.history["train"].append(float(np.mean(running)))
                tb.add_scalar("loss/train", float(np.mean(running)), self.step)
                running = []
            if self.step % every == 0 or self.step == self.steps:
                value = evaluate()
                self.history["eval_step"].append(self.step)
                self.history["eval"].append(value)
                tb.add_scalar("loss/eval", value, self.step)
            if self.step % ck_every == 0 or self.step == self.steps:
                self.save()
        tb.close()
        if start == self.steps and not (self.ck_dir / "model.safetensors").exists():
            self.save()
        _plot(self.history, self.out / "loss.png")
        return time.perf_counter() - t0


def run_metrics(
    learner: str, steps: int, train_s: float, t_start: float, samples: tuple[int, int], episodes: tuple[int, int]
) -> dict[str, Any]:
    """The head of a learner's metrics: steps, times, and the train / held-out sizes (samples and episodes)."""
    return {
        "learner": learner,
        "steps": steps,
        "train_s": round(train_s, 1),
        "wall_s": round(time.perf_counter() - t_start, 1),
        "train_samples": samples[0],
        "eval_samples": samples[1],
        "train_episodes": episodes[0],
        "eval_episodes": episodes[1],
    }


def _write_metrics(out: Path, metrics: dict[str, Any]) -> None:
    tmp = out / "metrics.json.tmp"
    tmp.write_text(json.dumps(metrics, indent=2, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, out / "metrics.json")


# ---------------------------------------------------------------- verifier


def verifier_arrays(samples: list[VerifierSample], encoder: VerifierEncoder, vocab: Any) -> tuple[np.ndarray, np.ndarray]:
    """Features and subgoal word ids of verifier samples (the deployed verifier's code path)."""
    x = (
        np.stack([encoder(s.observation, s.subgoal, s.plan, s.subgoal_index, s.chunks_on_subgoal) for s in samples])
        if samples
        else np.zeros((0, encoder.dim), np.float32)
    )
    ids = np.stack([vocab.ids(s.subgoal, 8) for s in samples]) if samples else np.zeros((0, 8), np.int64)
    return x, ids


def verifier_images(samples: list[VerifierSample], camera: str) -> np.ndarray:
    """The camera images of verifier samples, (N, H, W, 3) uint8; a sample without it is a one-line error."""
    shapes = {np.asarray(s.observation.get(camera, np.zeros(0))).shape for s in samples}
    if len(shapes) != 1 or len(next(iter(shapes))) != 3:
        raise ConfigError(
            "learner.image", f"the traces' observations have no camera image {camera!r} of one size", hint="collect with env.vision=true"
        )
    return np.stack([np.asarray(s.observation[camera], dtype=np.uint8) for s in samples])


def train_verifier(learner: dict[str, Any], data: Any, out: Path, seed: int = 0, log: Any = print) -> dict[str, Any]:
    """Train (or resume) a learned verifier into ``out``; return the metrics (held-out accuracy and confusion)."""
    import torch

    from learning import features as F

    t_start = time.perf_counter()
    torch.set_num_threads(int(learner.get("threads", 1)))
    runs = data_dirs(data)
    samples: list[VerifierSample] = samples_from_runs(runs, ["verifier"])["verifier"]
    if not samples:
        raise ConfigError("data", "no verifier calls in the traces", hint="collect with a loop that has a verify phase (verifier=oracle)")
    camera = learner.get("image")
    images = verifier_images(samples, str(camera)) if camera else None
    encoder = VerifierEncoder.fit([s.observation for s in samples], [s.plan for s in samples])
    vocab = F.Vocab(sorted({w for s in samples for w in F.words(s.subgoal)}))
    classes = sorted({s.label for s in samples})
    y = np.array([classes.index(s.label) for s in samples])
    x, ids = verifier_arrays(samples, encoder, vocab)
    train_eps, eval_eps = split_episodes([s.episode for s in samples], float(learner["eval_fraction"]), seed)
    tr = np.array([i for i, s in enumerate(samples) if s.episode in train_eps])
    ev = np.array([i for i, s in enumerate(samples) if s.episode in eval_eps], dtype=np.int64)
    f_mean, f_std = x[tr].mean(0), np.maximum(x[tr].std(0), 1e-3)
    xn = ((x - f_mean) / f_std).astype(np.float32)
    counts = np.bincount(y[tr], minlength=len(classes)).astype(np.float64)
    weights = torch.tensor((counts.sum() / np.maximum(counts, 1) / len(classes)) ** 0.5, dtype=torch.float32)
    torch.manual_seed(seed)
    config = {
        "format": VERIFIER_FORMAT,
        "version": 1,
        "classes": classes,
        "encoder": encoder.config(),
        "vocab": vocab.tokens,
        "feat_dim": int(x.shape[1]),
        "hidden": int(learner["hidden"]),
        "layers": int(learner["layers"]),
        "text_dim": int(learner["text_dim"]),
        "image": camera or None,
        "image_shape": list(images.shape[1:]) if images is not None else None,
        "channels": int(learner.get("channels", 32)),
        "data": runs,
        "seed": seed,
        "train_episodes": len(train_eps),
        "eval_episodes": sorted(eval_eps),
        "learner": learner,
    }
    net = build_net(config)
    fit = Fit(net, learner, out, config, {"f_mean": f_mean, "f_std": f_std}, seed, log)
    xt, it, yt = torch.from_numpy(xn), torch.from_numpy(ids), torch.from_numpy(y)
    imt = torch.from_numpy(images) if images is not None else None
    shift = int(learner.get("shift", 4))

    def inputs(r: Any, augment: bool = False) -> tuple[Any, ...]:
        if imt is None:
            return xt[r], it[r]
        img = imt[r]
        if augment and shift > 0:  # one random shift of the batch (edge-padded): positions by a few pixels
            dy, dx = (int(v) for v in fit.rng.integers(-shift, shift + 1, size=2))
            img = torch.nn.functional.pad(img.permute(0, 3, 1, 2).float(), (shift,) * 4, mode="replicate")
            h, w = imt.shape[1:3]
            img = img[:, :, shift + dy : shift + dy + h, shift + dx : shift + dx + w].permute(0, 2, 3, 1).to(torch.uint8)
        return xt[r], it[r], img

    def predict(r: Any) -> Any:
        return torch.cat([net(*inputs(r[i : i + 512])) for i in range(0, len(r), 512)]) if len(r) else torch.zeros(0, len(classes))

    def loss_on(rows: np.ndarray) -> Any:
        r = torch.from_numpy(tr[rows])
        return torch.nn.functional.cross_entropy(net(*inputs(r, augment=True)), yt[r], weight=weights)

    def evaluate() -> float:
        if len(ev) == 0:
            return float("nan")
        net.eval()
        with torch.no_grad():
            r = torch.from_numpy(ev)
            value = float(torch.nn.functional.cross_entropy(predict(r), yt[r]))
        net.train()
        return value

    log(
        f"verifier samples: {len(samples)} calls ({len(tr)} train, {len(ev)} eval), {x.shape[1]} features, classes {dict(Counter(s.label for s in samples))}"
    )
    train_s = fit.run(len(tr), loss_on, evaluate)
    net.eval()
    with torch.no_grad():
        pred = predict(torch.arange(len(samples))).argmax(1).numpy()
    metrics = {
        **run_metrics("verifier", fit.step, train_s, t_start, (len(tr), len(ev)), (len(train_eps), len(eval_eps))),
        "classes": classes,
        "train_accuracy": float((pred[tr] == y[tr]).mean()) if len(tr) else None,
        "eval_accuracy": float((pred[ev] == y[ev]).mean()) if len(ev) else None,
        "eval_confusion": confusion(y[ev], pred[ev], classes) if len(ev) else {},
        "parameters": sum(p.numel() for p in net.parameters()),
        "checkpoint": str(fit.ck_dir),
    }
    _write_metrics(out, metrics)
    log(
        f"trained {fit.step} steps in {train_s:.0f}s: accuracy train {metrics['train_accuracy']}, held-out {metrics['eval_accuracy']} → {fit.ck_dir}"
    )
    return metrics


def confusion(y: np.ndarray, pred: np.ndarray, classes: list[str]) -> dict[str, dict[str, int]]:
    """``{true: {predicted: count}}``."""
    out: dict[str, dict[str, int]] = defaultdict(dict)
    for a, b in zip(y.tolist(), pred.tolist(), strict=True):
        out[classes[a]][classes[b]] = out[classes[a]].get(classes[b], 0) + 1
    return dict(out)


# ---------------------------------------------------------------- scheduler


def scheduler_arrays(samples: list[SchedulerSample], encoder: PsiEncoder) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Ψ features, admissible masks, label indices) of scheduler samples."""
    x = np.stack([encoder(s.context) for s in samples]) if samples else np.zeros((0, encoder.dim), np.float32)
    m = np.stack([encoder.mask(s.admissible) for s in samples]) if samples else np.zeros((0, len(encoder.labels)), bool)
    y = np.array([encoder.label_index(s.label) for s in samples], dtype=np.int64)
    return x, m, y


def scheduler_data(runs: list[str], codes: list[str] | None = None, model: str = "mlp") -> tuple[list[SchedulerSample], PsiEncoder]:
    """Scheduler samples of the runs and the encoder of their (single) loop (Ψ's tokens for ``model=gru``)."""
    from engine import validate_config
    from learning.agentic.samples import run_config, run_traces

    samples: list[SchedulerSample] = samples_from_runs(runs, ["scheduler"])["scheduler"]
    if not samples:
        raise ConfigError("data", "no scheduler decisions in the traces")
    compiled = validate_config(run_config(run_traces(runs)[0][0])).compiled
    seen = {str(e.get("code")) for s in samples for e in s.context.get("errors", [])} | {
        str((s.context.get("artifacts", {}).get("verification") or {}).get("summary", {}).get("failure")) for s in samples
    }
    codes = codes if codes is not None else sorted(c for c in seen if c not in ("None", ""))
    encoder = PsiTokens.of_loop(compiled, codes) if model == "gru" else PsiEncoder.of_loop(compiled, codes)
    return samples, encoder


def decision_metrics(net: Any, x: np.ndarray, m: np.ndarray, y: np.ndarray) -> dict[str, float]:
    """Agreement with the labels unmasked and masked, and the unmasked invalid (not admissible) rate."""
    import torch

    from learning.agentic.nets import masked_logits

    if len(y) == 0:
        return {}
    with torch.no_grad():
        logits = net(torch.from_numpy(x))
        free = logits.argmax(1).numpy()
        masked = masked_logits(logits, torch.from_numpy(m)).argmax(1).numpy()
    return {
        "agreement_unmasked": float((free == y).mean()),
        "agreement_masked": float((masked == y).mean()),
        "invalid_unmasked": float((~m[np.arange(len(y)), free]).mean()),
        "invalid_masked": float((~m[np.arange(len(y)), masked]).mean()),
    }


def train_scheduler(learner: dict[str, Any], data: Any, out: Path, seed: int = 0, log: Any = print) -> dict[str, Any]:
    """Train (or resume) a learned scheduler into ``out``; return the metrics on held-out episodes."""
    import torch

    t_start = time.perf_counter()
    torch.set_num_threads(int(learner.get("threads", 1)))
    runs = data_dirs(data)
    model = str(learner.get("model", "mlp"))
    if model not in ("mlp", "gru"):
        raise ConfigError("learner.model", f"unknown scheduler model {model!r}", hint="mlp (a feature row of Ψ) or gru (Ψ's tokens)")
    samples, encoder = scheduler_data(runs, model=model)
    teachers = set(learner.get("teachers") or ["rule"])
    pos_ok = np.array([s.blocked is None and s.scheduler in teachers and encoder.label_index(s.label) >= 0 for s in samples], dtype=bool)
    neg_ok = np.array([s.blocked is not None and encoder.label_index(s.label) >= 0 for s in samples], dtype=bool)
    if not pos_ok.any():
        raise ConfigError(
            "learner.teachers",
            f"no decisions by {sorted(teachers)} in the traces",
            hint="collect with scheduler=rule, or set learner.teachers",
        )
    x, m, y = scheduler_arrays(samples, encoder)
    cap = learner.get("episodes")
    eps = sorted({s.episode for s, ok in zip(samples, pos_ok, strict=True) if ok})
    train_eps, eval_eps = split_episodes(eps, float(learner["eval_fraction"]), seed)
    if cap is not None:
        train_eps = set(sorted(train_eps)[: int(cap)])
    ep = np.array([s.episode for s in samples])
    tr_pos = np.flatnonzero(pos_ok & np.isin(ep, sorted(train_eps)))
    tr_neg = np.flatnonzero(neg_ok & ~np.isin(ep, sorted(eval_eps)))
    ev = np.flatnonzero(pos_ok & np.isin(ep, sorted(eval_eps)))
    torch.manual_seed(seed)
    config = {
        "format": SCHEDULER_FORMAT,
        "version": 1,
        "classes": encoder.labels,
        "encoder": encoder.config(),
        "feat_dim": int(encoder.dim),
        "hidden": int(learner["hidden"]),
        "layers": int(learner["layers"]),
        "model": model,
        "emb": int(learner.get("emb", 32)),
        "token_vocab": getattr(encoder, "vocab", None),
        "data": runs,
        "seed": seed,
        "teachers": sorted(teachers),
        "train_episodes": len(train_eps),
        "eval_episodes": sorted(eval_eps),
        "learner": learner,
        "algo": "sft",
    }
    net = build_net(config)
    fit = Fit(net, learner, out, config, {}, seed, log)
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    lam = float(learner.get("negative_weight", 0.5))

    def loss_on(rows: np.ndarray) -> Any:
        r = torch.from_numpy(tr_pos[rows])
        loss = torch.nn.functional.cross_entropy(net(xt[r]), yt[r])
        if lam > 0 and len(tr_neg):
            nr = torch.from_numpy(tr_neg[fit.rng.integers(0, len(tr_neg), size=min(len(tr_neg), max(8, len(rows) // 4)))])
            p = torch.softmax(net(xt[nr]), 1).gather(1, yt[nr][:, None]).squeeze(1)
            loss = loss + lam * -torch.log1p(-p.clamp(max=1 - 1e-6)).mean()
        return loss

    def evaluate() -> float:
        if len(ev) == 0:
            return float("nan")
        net.eval()
        with torch.no_grad():
            r = torch.from_numpy(ev)
            value = float(torch.nn.functional.cross_entropy(net(xt[r]), yt[r]))
        net.train()
        return value

    log(
        f"scheduler samples: {len(samples)} proposals ({len(tr_pos)} train, {len(ev)} eval, {len(tr_neg)} blocked negatives), Ψ → {encoder.dim} features, {len(encoder.labels)} decisions"
    )
    train_s = fit.run(len(tr_pos), loss_on, evaluate)
    net.eval()
    metrics = {
        "learner": "scheduler",
        "algo": "sft",
        "steps": fit.step,
        "train_s": round(train_s, 1),
        "wall_s": round(time.perf_counter() - t_start, 1),
        "train_decisions": len(tr_pos),
        "eval_decisions": len(ev),
        "negatives": len(tr_neg),
        "negative_codes": dict(Counter(samples[i].blocked for i in tr_neg)),
        "train_episodes": len(train_eps),
        "eval_episodes": len(eval_eps),
        "train": decision_metrics(net, x[tr_pos], m[tr_pos], y[tr_pos]),
        "eval": decision_metrics(net, x[ev], m[ev], y[ev]),
        "parameters": sum(p.numel() for p in net.parameters()),
        "checkpoint": str(fit.ck_dir),
    }
    _write_metrics(out, metrics)
    log(f"trained {fit.step} steps in {train_s:.0f}s: held-out {metrics['eval']} → {fit.ck_dir}")
    return metrics


def _train_planner(learner: dict[str, Any], data: Any, out: Path, seed: int = 0, log: Any = print) -> dict[str, Any]:
    from learning.agentic.planner import train_planner

    return train_planner(learner, data, out, seed=seed, log=log)


LEARNERS = {"verifier": train_verifier, "scheduler": train_scheduler, "planner": _train_planner}


def train_agentic(c: dict[str, Any], out: Path) -> float:
    """``esk train learner=verifier|scheduler|planner [algo=grpo init=CHECKPOINT]`` (called by :func:`learning.train.train_app`)."""
    learner = c.get("learner") or {}
    name = learner.get("name")
    algo = c.get("algo") or "sft"
    seed = int(c.get("seed", 0))
    log = lambda m: print(m, flush=True)
    if algo == "grpo":
        if name != "scheduler":
            raise ConfigError("algo", "GRPO trains the scheduler only", hint="esk train learner=scheduler algo=grpo init=CHECKPOINT")
        if not c.get("init"):
            raise ConfigError(
                "init", "GRPO starts from an SFT checkpoint", hint="esk train learner=scheduler algo=grpo init=DIR/checkpoint"
            )
        from learning.agentic.grpo import train_grpo

        metrics = train_grpo(learner, str(c["init"]), out, seed=seed, log=log)
        return float(metrics.get("success", 0.0))
    if algo != "sft":
        raise ConfigError("algo", f"unknown algo {algo!r}", hint="sft or grpo")
    if not c.get("data"):
        raise ConfigError(
            "data", "no run dirs given", hint=f"esk train learner={name} data=RUN_DIR[,RUN_DIR...] (dirs written by esk run / esk collect)"
        )
    metrics = LEARNERS[name](learner, c["data"], out, seed=seed, log=log)
    ev = metrics.get("eval") or {}
    return float(metrics.get("eval_accuracy") or ev.get("agreement_masked") or ev.get("plan_exact") or 0.0)
