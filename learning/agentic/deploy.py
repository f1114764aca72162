"""``verifier=learned`` and ``scheduler=learned``: checkpoints of ``esk train`` behind the engine's interfaces.

The learned verifier reads only its :class:`~engine.VerifyRequest` (observation, subgoal, index, plan, chunks
spent; never ``world``) and answers a :class:`~engine.Verdict`. The learned scheduler reads only Ψ (the view's
``context()``) and the admissible set; with ``mask=true`` its output is restricted to the admissible set, with
``mask=false`` it may propose anything and the guards block what is not allowed (the invalid-decision rate).
Every proposal is kept in :attr:`LearnedScheduler.steps` (encoding, mask, choice, log-probability) for GRPO.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from engine import AdvanceStage, ConfigError, FinishRun, InfraFailure, RunSkill, Verdict
from learning.agentic.encode import PsiEncoder, VerifierEncoder, psi_encoder
from learning.agentic.samples import CONTINUE, DONE

VERIFIER_FORMAT = "embodiedskills.learned_verifier"
SCHEDULER_FORMAT = "embodiedskills.learned_scheduler"


def load_checkpoint(path: str | Path, key: str, fmt: str) -> tuple[dict[str, Any], dict[str, Any]]:
    """(tensors, config) of a checkpoint dir of format ``fmt``; a missing or foreign one is a one-line ConfigError at ``key``."""
    from learning import checkpoint as ck

    p = Path(path)
    if not p.exists():
        raise ConfigError(key, f"no such checkpoint: {p}", hint="pass the checkpoint dir `esk train` wrote (…/checkpoint)")
    tensors, config = ck.load(p)
    if config.get("format") != fmt:
        raise ConfigError(str((p if p.is_dir() else p.parent) / ck.CONFIG), f"format: {config.get('format')!r} is not a {fmt} checkpoint")
    return tensors, config


def build_net(config: dict[str, Any], tensors: dict[str, Any] | None = None, path: str | Path = "") -> Any:
    """The classifier a checkpoint config describes (weights loaded when ``tensors`` is given)."""
    from learning.agentic.nets import Classifier, ImageClassifier, SeqClassifier

    classes = len(config["classes"])
    if config.get("model", "mlp") == "gru":  # the sequence scheduler over Ψ's tokens
        net = SeqClassifier(len(config["token_vocab"]), classes, hidden=config["hidden"], emb=config.get("emb", 32))
    else:
        kw = {
            "hidden": config["hidden"],
            "layers": config["layers"],
            "vocab": len(config.get("vocab") or []),
            "text_dim": config.get("text_dim", 32),
        }
        if config.get("image"):  # the verifier that sees the camera image
            net = ImageClassifier(config["feat_dim"], classes, channels=config.get("channels", 32), **kw)
        else:
            net = Classifier(config["feat_dim"], classes, **kw)
    if tensors is not None:
        try:
            net.load_state_dict({k[len("net.") :]: v for k, v in tensors.items() if k.startswith("net.")})
        except RuntimeError as e:
            raise ConfigError(str(Path(path)), f"weights: do not fit the model in config.json ({str(e).splitlines()[0][:100]})") from None
        net.eval()
    return net


class LearnedVerifier:
    """``verify(request) -> Verdict`` from a learned-verifier checkpoint (no privileged state)."""

    needs_world = False

    def __init__(self, net: Any, config: dict[str, Any], norm: dict[str, np.ndarray]) -> None:
        from learning import features as F

        self.net, self.config, self.norm = net, config, norm
        self.encoder = VerifierEncoder(config["encoder"]["robot_keys"], config["encoder"]["verbs"])
        self.classes = list(config["classes"])
        self.vocab = F.Vocab(config["vocab"][2:])
        self.seconds: list[float] = []

    @classmethod
    def load(cls, path: str | Path, threads: int = 1) -> LearnedVerifier:
        """Load a checkpoint dir written by ``esk train learner=verifier``."""
        import torch

        tensors, config = load_checkpoint(path, "verifier.checkpoint", VERIFIER_FORMAT)
        torch.set_num_threads(int(threads))
        norm = {k[len("norm.") :]: v.numpy() for k, v in tensors.items() if k.startswith("norm.")}
        return cls(build_net(config, tensors, path), config, norm)

    def inputs(self, obs: Any, subgoal: str, plan: list[str], index: int, chunks: int) -> tuple[np.ndarray, np.ndarray]:
        """Model inputs for one request (the training code path, a batch of one)."""
        try:
            x = self.encoder(obs, subgoal, plan, index, chunks)
        except KeyError as e:
            raise InfraFailure("verifier_unavailable", f"learned verifier: {e}") from None
        x = (x - self.norm["f_mean"]) / self.norm["f_std"]
        return x[None].astype(np.float32), self.vocab.ids(subgoal, 8)[None]

    def image(self, obs: Any) -> np.ndarray | None:
        """The camera image the verifier was trained on (a batch of one), or None for a features-only verifier."""
        key = self.config.get("image")
        if not key:
            return None
        img = obs.get(key) if hasattr(obs, "get") else None
        if img is None or np.asarray(img).shape != tuple(self.config["image_shape"]):
            raise InfraFailure(
                "verifier_unavailable", f"learned verifier: the observation lacks the camera image {key!r} {self.config['image_shape']}"
            )
        return np.ascontiguousarray(img, dtype=np.uint8)[None]  # a rendered frame may be a flipped (negative-stride) view

    def verify(self, request: Any) -> Verdict:
        """The most likely verdict class, turned into the loop's route."""
        import torch

        t0 = time.perf_counter()
        plan = [s.text for s in request.plan]
        x, ids = self.inputs(request.observation, request.subgoal.text, plan, int(request.subgoal_index), int(request.chunks_on_subgoal))
        img = self.image(request.observation)
        with torch.no_grad():
            extra = () if img is None else (torch.from_numpy(img),)
            logits = self.net(torch.from_numpy(x), torch.from_numpy(ids), *extra)[0]
        label = self.classes[int(logits.argmax())]
        self.seconds.append(time.perf_counter() - t0)
        return verdict_of(label, int(request.subgoal_index), len(plan))


def verdict_of(label: str, index: int, plan_len: int) -> Verdict:
    """A verdict class as the oracle would have answered it: done → advance (finish after the last subgoal)."""
    if label == DONE:
        return Verdict("finish" if index >= plan_len - 1 else "advance", done=True)
    if label == CONTINUE:
        return Verdict("continue")
    return Verdict("recover", failure=label)


@dataclass
class Proposal:
    """One proposal of the learned scheduler: its input, the admissible mask, the label chosen and its log-probability."""

    x: np.ndarray
    mask: np.ndarray
    action: int
    logp: float
    step: int = -1  # the loop step it was made at


class LearnedScheduler:
    """``propose(view)`` from a learned-scheduler checkpoint: Ψ → a decision label (masked or not)."""

    def __init__(
        self,
        net: Any,
        config: dict[str, Any],
        compiled: Any,
        *,
        mask: bool = True,
        sample: bool = False,
        temperature: float = 1.0,
        seed: int = 0,
    ) -> None:
        self.net, self.config = net, config
        self.encoder = psi_encoder(config["encoder"])
        self.compiled = compiled
        self.mask, self.sample, self.temperature = bool(mask), bool(sample), float(temperature)
        self.seed = seed
        self.steps: list[Proposal] = []
        self.reset(seed)

    @classmethod
    def load(
        cls,
        path: str | Path,
        compiled: Any,
        *,
        mask: bool = True,
        sample: bool = False,
        temperature: float = 1.0,
        seed: int = 0,
        threads: int = 1,
    ) -> LearnedScheduler:
        """Load a checkpoint dir written by ``esk train learner=scheduler``; it must have been trained on this loop's decisions."""
        import torch

        tensors, config = load_checkpoint(path, "scheduler.checkpoint", SCHEDULER_FORMAT)
        here = PsiEncoder.of_loop(compiled).config()
        trained = config["encoder"]
        for key in ("labels", "phases", "kinds"):
            if here[key] != trained[key]:
                raise ConfigError(
                    "scheduler.checkpoint",
                    f"the checkpoint was trained on a loop with other {key} ({trained[key][:4]}…)",
                    hint="deploy it on the loop it was trained on",
                )
        torch.set_num_threads(int(threads))
        return cls(build_net(config, tensors, path), config, compiled, mask=mask, sample=sample, temperature=temperature, seed=seed)

    def reset(self, seed: int) -> None:
        """New episode: reseed the sampler, clear the recorded proposals."""
        self.rng = np.random.default_rng(seed + 104729 * self.seed)
        self.steps = []

    def propose(self, view: Any) -> Any:
        """The chosen decision; an admissible choice is the admissible decision itself (its payload kept)."""
        import torch

        ctx = view.context()
        x = self.encoder(ctx)
        labels = [d.label() for d in view.admissible]
        m = self.encoder.mask(labels)
        with torch.no_grad():
            logits = self.net(torch.from_numpy(x[None]))[0].double().numpy()
        if self.mask and m.any():
            logits = np.where(m, logits, -np.inf)
        z = logits / max(self.temperature, 1e-6)
        p = np.exp(z - z.max())
        p /= p.sum()
        a = int(self.rng.choice(len(p), p=p)) if self.sample else int(np.argmax(logits))
        self.steps.append(Proposal(x, m, a, float(np.log(max(p[a], 1e-300))), int(getattr(view, "step", -1))))
        label = self.encoder.labels[a]
        for d in view.admissible:
            if d.label() == label:
                return d
        if label == "advance":
            return AdvanceStage()
        if label == "finish":
            return FinishRun("learned scheduler")
        return RunSkill(label[len("run:") :], {}, view.phase)
