"""The learned planner: ``esk train learner=planner data=RUN_DIR[,…]``, then ``planner=learned planner.checkpoint=…``.

Input: the planner interface's own fields, the instruction and the first observation (never the task's plan
template, never privileged state). Output: the plan, a sequence of subgoal texts, each with a chunk budget.

Model: a GRU encodes the instruction's words; an MLP the observation's numeric readings (the keys every training
observation had, z-scored); together they start (and are read at every step by) a GRU decoder that writes the plan word by word (``<sep>`` ends a
subgoal, ``<eos>`` the plan) and, at each ``<sep>``, regresses the log of that subgoal's chunk budget. Targets are
the plans the deployed planner returned in the traces (:func:`~learning.agentic.samples.planner_samples`) and the
budgets estimated from the demonstrations' chunk counts (:func:`~learning.agentic.samples.chunk_budgets`); the same
estimate is written to ``OUT/budgets.json`` for ``planner=template planner.budgets=OUT/budgets.json``.
"""

from __future__ import annotations

import json
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from engine import ConfigError, InfraFailure, Subgoal
from learning.agentic.encode import fixed_readings
from learning.agentic.samples import PlannerSample, chunk_budgets, planner_samples, run_config, run_traces

PLANNER_FORMAT = "embodiedskills.learned_planner"
PAD, BOS, EOS, SEP = "<pad>", "<bos>", "<eos>", "<sep>"
#: Instruction words the encoder reads.
MAX_INSTRUCTION = 32


def _numeric(v: Any) -> bool:
    a = np.asarray(v)
    return a.dtype.kind in "fiub" and not (a.dtype == np.uint8 and a.ndim == 3)


class PlanCoder:
    """Instruction words → ids, observation → a fixed feature row, plan ↔ target token ids (layout fixed at training)."""

    def __init__(self, words: Sequence[str], tokens: Sequence[str], obs_keys: Sequence[tuple[str, int]]) -> None:
        self.words = [PAD, "<unk>", *[w for w in words if w not in (PAD, "<unk>")]]
        self.tokens = [PAD, BOS, EOS, SEP, *[t for t in tokens if t not in (PAD, BOS, EOS, SEP)]]
        self.obs_keys = [(str(k), int(n)) for k, n in obs_keys]
        self._w = {w: i for i, w in enumerate(self.words)}
        self._t = {t: i for i, t in enumerate(self.tokens)}

    @classmethod
    def fit(cls, samples: Sequence[PlannerSample]) -> PlanCoder:
        """Vocabularies from the training samples; observation keys numeric and present in every observation."""
        words = sorted({w for s in samples for w in s.instruction.lower().split()})
        tokens = sorted({w for s in samples for t in s.plan for w in t.split()})
        common = set(samples[0].observation) if samples else set()
        for s in samples:
            common &= set(s.observation)
        first = samples[0].observation if samples else {}
        keys = sorted(k for k in common if _numeric(first[k]))
        return cls(words, tokens, [(k, int(np.asarray(first[k]).size)) for k in keys])

    def config(self) -> dict[str, Any]:
        """What a checkpoint stores to rebuild this coder."""
        return {"words": self.words[2:], "tokens": self.tokens[4:], "obs_keys": self.obs_keys}

    @property
    def obs_dim(self) -> int:
        """Length of an observation row."""
        return sum(n for _, n in self.obs_keys)

    def instruction_ids(self, text: str) -> np.ndarray:
        """Word ids of the instruction, padded or cut to :data:`MAX_INSTRUCTION`."""
        out = np.zeros(MAX_INSTRUCTION, dtype=np.int64)
        for i, w in enumerate(text.lower().split()[:MAX_INSTRUCTION]):
            out[i] = self._w.get(w, 1)
        return out

    def observation(self, obs: Mapping[str, Any]) -> np.ndarray:
        """The readings the planner was trained on (a missing key is a KeyError naming it)."""
        parts = fixed_readings(obs, self.obs_keys, "the planner was trained on another env")
        return np.concatenate(parts).astype(np.float32) if parts else np.zeros(0, np.float32)

    def target(self, plan: Sequence[str], budgets: Sequence[int], length: int) -> tuple[np.ndarray, np.ndarray]:
        """(token ids ``w w <sep> … <eos>`` padded to ``length``, log budget at each ``<sep>`` and NaN elsewhere)."""
        ids, logb = [], []
        for i, text in enumerate(plan):
            for w in text.split():
                ids.append(self._t.get(w, 0))
                logb.append(np.nan)
            ids.append(self._t[SEP])
            b = budgets[i] if i < len(budgets) else 0
            logb.append(np.log(b) if b and b > 0 else np.nan)
        ids.append(self._t[EOS])
        logb.append(np.nan)
        ids, logb = ids[:length], logb[:length]
        pad = length - len(ids)
        return np.array(ids + [0] * pad, dtype=np.int64), np.array(logb + [np.nan] * pad, dtype=np.float32)

    def target_length(self, plans: Sequence[Sequence[str]]) -> int:
        """Tokens of the longest plan (with separators and ``<eos>``)."""
        return max((sum(len(t.split()) + 1 for t in p) + 1 for p in plans), default=1)


def build_net(config: dict[str, Any]) -> Any:
    """The planner net a checkpoint config describes."""
    import torch
    from torch import nn

    class PlannerNet(nn.Module):
        """(instruction ids, observation row) → decoder start; decoder → next-token logits and log budgets."""

        def __init__(self, words: int, tokens: int, obs_dim: int, hidden: int, emb: int) -> None:
            super().__init__()
            self.word = nn.Embedding(words, emb, padding_idx=0)
            self.enc = nn.GRU(emb, hidden, batch_first=True)
            self.obs = nn.Sequential(nn.Linear(obs_dim, hidden), nn.GELU()) if obs_dim else None
            self.start = nn.Sequential(nn.Linear(hidden * (2 if obs_dim else 1), hidden), nn.Tanh())
            self.tok = nn.Embedding(tokens, emb, padding_idx=0)
            self.dec = nn.GRU(emb + hidden, hidden, batch_first=True)  # every step also reads the encoding
            self.head = nn.Linear(hidden, tokens)
            self.budget = nn.Linear(hidden, 1)

        def encode(self, ids: torch.Tensor, obs: torch.Tensor) -> torch.Tensor:
            lengths = (ids > 0).sum(1).clamp(min=1)
            out, _ = self.enc(self.word(ids))
            h = out[torch.arange(len(ids)), lengths - 1]  # the state after the last real word
            if self.obs is not None:
                h = torch.cat([h, self.obs(obs)], dim=1)
            return self.start(h)[None]

        def forward(self, ids: torch.Tensor, obs: torch.Tensor, inp: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            h = self.encode(ids, obs)
            e = self.tok(inp)
            out, _ = self.dec(torch.cat([e, h[0][:, None].expand(-1, e.shape[1], -1)], dim=2), h)
            return self.head(out), self.budget(out).squeeze(-1)

        def step(self, tok: torch.Tensor, h: torch.Tensor, ctx: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
            out, h = self.dec(torch.cat([self.tok(tok), ctx[0]], dim=1)[:, None], h)
            return self.head(out[:, 0]), self.budget(out[:, 0]).squeeze(-1), h

    return PlannerNet(
        len(config["coder"]["words"]) + 2, len(config["coder"]["tokens"]) + 4, config["obs_dim"], config["hidden"], config["emb"]
    )


def decode(net: Any, coder: PlanCoder, ids: np.ndarray, obs: np.ndarray, max_len: int) -> list[tuple[str, int | None]]:
    """Greedy plans for a batch: per row, (subgoal text, budget or None) in order."""
    import torch

    with torch.no_grad():
        ids_t, obs_t = torch.from_numpy(ids), torch.from_numpy(obs)
        h = ctx = net.encode(ids_t, obs_t)
        tok = torch.full((len(ids),), coder.tokens.index(BOS), dtype=torch.long)
        rows: list[list[int]] = [[] for _ in range(len(ids))]
        budgets: list[list[float]] = [[] for _ in range(len(ids))]
        done = np.zeros(len(ids), dtype=bool)
        for _ in range(max_len):
            logits, logb, h = net.step(tok, h, ctx)
            tok = logits.argmax(1)
            for r, (t, b) in enumerate(zip(tok.tolist(), logb.tolist(), strict=True)):
                if done[r]:
                    continue
                rows[r].append(t)
                budgets[r].append(b)
                done[r] = t == coder.tokens.index(EOS)
            if done.all():
                break
    return [_plan_of(coder, r, b) for r, b in zip(rows, budgets, strict=True)]


def _plan_of(coder: PlanCoder, toks: list[int], logb: list[float]) -> list[tuple[str, int | None]]:
    plan, words = [], []
    for t, b in zip(toks, logb, strict=True):
        name = coder.tokens[t]
        if name == EOS:
            break
        if name == SEP:
            if words:
                plan.append((" ".join(words), max(1, round(float(np.exp(np.clip(b, -5, 6)))))))
            words = []
        elif name not in (PAD, BOS):
            words.append(name)
    if words:
        plan.append((" ".join(words), None))
    return plan


def known_budgets(plans: list[list[tuple[str, int | None]]], budgets: Mapping[str, int]) -> list[list[tuple[str, int | None]]]:
    """Budgets only for subgoal verbs the training data gave a budget (the others get the loop's own: None)."""
    return [[(t, b if t.split()[0].lower() in budgets else None) for t, b in p] for p in plans]


class LearnedPlanner:
    """``plan(instruction, template, observation)`` from a checkpoint; the template is not read."""

    def __init__(self, net: Any, config: dict[str, Any], norm: dict[str, np.ndarray], budgets: bool = True) -> None:
        c = config["coder"]
        self.net, self.config, self.norm = net, config, norm
        self.coder = PlanCoder(c["words"], c["tokens"], c["obs_keys"])
        self.use_budgets = bool(budgets) and bool(config.get("budgets"))
        self.max_len = int(config["max_len"])

    @classmethod
    def load(cls, path: str | Path, threads: int = 1, budgets: bool = True) -> LearnedPlanner:
        """Load a checkpoint dir written by ``esk train learner=planner``."""
        import torch

        from learning.agentic.deploy import load_checkpoint

        tensors, config = load_checkpoint(path, "planner.checkpoint", PLANNER_FORMAT)
        torch.set_num_threads(int(threads))
        net = build_net(config)
        try:
            net.load_state_dict({k[len("net.") :]: v for k, v in tensors.items() if k.startswith("net.")})
        except RuntimeError as e:
            raise ConfigError(str(Path(path)), f"weights: do not fit the model in config.json ({str(e).splitlines()[0][:100]})") from None
        net.eval()
        norm = {k[len("norm.") :]: v.numpy() for k, v in tensors.items() if k.startswith("norm.")}
        return cls(net, config, norm, budgets)

    def inputs(self, instruction: str, observation: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """Model inputs for one call (the training code path, a batch of one)."""
        try:
            x = self.coder.observation(observation)
        except KeyError as e:
            raise InfraFailure("planner_unavailable", f"learned planner: {e}") from None
        x = ((x - self.norm["o_mean"]) / self.norm["o_std"]).astype(np.float32)
        return self.coder.instruction_ids(instruction)[None], x[None]

    def plan(self, instruction: str, template: Sequence[str], observation: Mapping[str, Any]) -> list[Subgoal]:
        """The decoded subgoals with their budgets (an empty decode is an empty plan: the loop's ``empty_plan``)."""
        ids, x = self.inputs(instruction, observation)
        out = known_budgets(decode(self.net, self.coder, ids, x, self.max_len), self.config.get("budgets") or {})[0]
        return [Subgoal.parse(t, b if self.use_budgets else None) for t, b in out]


# ---------------------------------------------------------------- training


def budgets_file(runs: Sequence[str], learner: Mapping[str, Any]) -> dict[str, Any]:
    """The chunk budgets per verb estimated from the runs' traces, as ``budgets.json`` holds them."""
    from policies.planners import BUDGETS_FORMAT

    traces = [p for _, p in run_traces(runs)]
    q, slack, ok = float(learner.get("quantile", 0.95)), int(learner.get("slack", 1)), bool(learner.get("successes_only", True))
    return {
        "format": BUDGETS_FORMAT,
        "budgets": chunk_budgets(traces, successes_only=ok, quantile=q, slack=slack),
        "quantile": q,
        "slack": slack,
        "successes_only": ok,
        "traces": len(traces),
        "data": list(runs),
    }


def planner_data(runs: Sequence[str], budgets: Mapping[str, int]) -> list[PlannerSample]:
    """Planner samples of the runs (with their templates), budgets from ``budgets`` by verb."""
    out: list[PlannerSample] = []
    for run_dir, path in run_traces(runs):
        template = list(run_config(run_dir)["task"].get("plan", []))
        out.extend(planner_samples(path, template=template))
    for s in out:
        s.budgets = [int(budgets.get(t.split()[0].lower(), 0)) for t in s.plan]
    return out


def plan_match(pred: Sequence[Sequence[tuple[str, int | None]]], samples: Sequence[PlannerSample]) -> dict[str, float]:
    """Exact match of the subgoal sequence, of sequence and budgets, and the mean absolute budget error (matched plans)."""
    if not samples:
        return {}
    seq = [[t for t, _ in p] == list(s.plan) for p, s in zip(pred, samples, strict=True)]
    full = [m and [b or 0 for _, b in p] == [int(b) for b in s.budgets] for m, p, s in zip(seq, pred, samples, strict=True)]
    errs = [abs((b or 0) - int(t)) for m, p, s in zip(seq, pred, samples, strict=True) if m for (_, b), t in zip(p, s.budgets, strict=True)]
    return {
        "plan_exact": float(np.mean(seq)),
        "plan_and_budgets_exact": float(np.mean(full)),
        "budget_mae": float(np.mean(errs)) if errs else float("nan"),
    }


def train_planner(learner: dict[str, Any], data: Any, out: Path, seed: int = 0, log: Any = print) -> dict[str, Any]:
    """Write ``OUT/budgets.json`` and train (or resume) a learned planner into ``OUT/checkpoint``; return the metrics."""
    import torch

    from learning.agentic.train import Fit, _write_metrics, data_dirs, run_metrics, split_episodes

    t_start = time.perf_counter()
    torch.set_num_threads(int(learner.get("threads", 1)))
    runs = data_dirs(data)
    stats = budgets_file(runs, learner)
    out.mkdir(parents=True, exist_ok=True)
    (out / "budgets.json").write_text(json.dumps(stats, indent=2) + "\n", encoding="utf-8")
    log(f"chunk budgets per verb from {stats['traces']} traces: {stats['budgets']} → {out / 'budgets.json'}")
    samples = planner_data(runs, stats["budgets"])
    if not samples:
        raise ConfigError("data", "no planner calls in the traces", hint="collect with a loop that has a plan phase (build_plan)")
    coder = PlanCoder.fit(samples)
    length = coder.target_length([s.plan for s in samples])
    x = np.stack([coder.observation(s.observation) for s in samples]) if coder.obs_dim else np.zeros((len(samples), 0), np.float32)
    ids = np.stack([coder.instruction_ids(s.instruction) for s in samples])
    tgt = [coder.target(s.plan, s.budgets, length) for s in samples]
    y = np.stack([t for t, _ in tgt])
    logb = np.stack([b for _, b in tgt])
    train_eps, eval_eps = split_episodes([s.episode for s in samples], float(learner["eval_fraction"]), seed)
    tr = np.array([i for i, s in enumerate(samples) if s.episode in train_eps], dtype=np.int64)
    ev = np.array([i for i, s in enumerate(samples) if s.episode in eval_eps], dtype=np.int64)
    o_mean = x[tr].mean(0) if coder.obs_dim else np.zeros(0)
    o_std = np.maximum(x[tr].std(0), 1e-3) if coder.obs_dim else np.ones(0)
    xn = ((x - o_mean) / o_std).astype(np.float32)
    torch.manual_seed(seed)
    config = {
        "format": PLANNER_FORMAT,
        "version": 1,
        "coder": coder.config(),
        "classes": coder.tokens,
        "feat_dim": coder.obs_dim,
        "obs_dim": coder.obs_dim,
        "max_len": length + 2,
        "hidden": int(learner["hidden"]),
        "emb": int(learner["emb"]),
        "budgets": stats["budgets"],
        "data": runs,
        "seed": seed,
        "train_episodes": len(train_eps),
        "eval_episodes": sorted(eval_eps),
        "learner": learner,
    }
    net = build_net(config)
    fit = Fit(net, learner, out, config, {"o_mean": o_mean, "o_std": o_std}, seed, log)
    it, xt, yt, bt = torch.from_numpy(ids), torch.from_numpy(xn), torch.from_numpy(y), torch.from_numpy(logb)
    bos = torch.full((len(samples), 1), coder.tokens.index(BOS), dtype=torch.long)
    inp = torch.cat([bos, yt[:, :-1]], dim=1)
    w_budget = float(learner.get("budget_weight", 1.0))

    def loss_of(r: Any) -> Any:
        logits, pb = net(it[r], xt[r], inp[r])
        loss = torch.nn.functional.cross_entropy(logits.reshape(-1, logits.shape[-1]), yt[r].reshape(-1), ignore_index=0)
        have = ~torch.isnan(bt[r])
        if have.any():
            loss = loss + w_budget * torch.nn.functional.mse_loss(pb[have], bt[r][have])
        return loss

    def loss_on(rows: np.ndarray) -> Any:
        return loss_of(torch.from_numpy(tr[rows]))

    def evaluate() -> float:
        if len(ev) == 0:
            return float("nan")
        net.eval()
        with torch.no_grad():
            value = float(loss_of(torch.from_numpy(ev)))
        net.train()
        return value

    log(
        f"planner samples: {len(samples)} calls ({len(tr)} train, {len(ev)} eval), {len(coder.words)} instruction words, "
        f"{len(coder.tokens)} plan tokens, {coder.obs_dim} observation numbers"
    )
    train_s = fit.run(len(tr), loss_on, evaluate)
    net.eval()
    pred = known_budgets(decode(net, coder, ids, xn, length + 2), stats["budgets"])
    metrics = {
        **run_metrics("planner", fit.step, train_s, t_start, (len(tr), len(ev)), (len(train_eps), len(eval_eps))),
        "budgets": stats["budgets"],
        "train": plan_match([pred[i] for i in tr], [samples[i] for i in tr]),
        "eval": plan_match([pred[i] for i in ev], [samples[i] for i in ev]),
        "parameters": sum(p.numel() for p in net.parameters()),
        "checkpoint": str(fit.ck_dir),
    }
    _write_metrics(out, metrics)
    log(f"trained {fit.step} steps in {train_s:.0f}s: held-out {metrics['eval']} → {fit.ck_dir}")
    return metrics
