"""The features actor's network: an MLP over request features, conditioned on the subgoal text, emitting a chunk.

The text encoder is trained here from scratch (no downloaded weights): word embeddings plus position
embeddings, averaged over the subgoal's words, and a second bag over the task name's words.

The chunk comes from one of two heads: ``regress`` (a linear map, trained with a masked L1: one answer per
request) or ``flow`` (:class:`FlowHead`, a velocity field integrated from noise, trained by flow matching: a
sample of the chunks the demonstrations hold for that request, so an upright grasp, a leaning one and a drag
are not averaged into none of them).
"""

from __future__ import annotations

import itertools

import torch
from torch import nn

MAX_WORDS = 8


class TextBag(nn.Module):
    """Mean of (word + position) embeddings over the non-pad tokens, then a GELU projection."""

    def __init__(self, vocab: int, dim: int) -> None:
        super().__init__()
        self.word = nn.Embedding(vocab, dim, padding_idx=0)
        self.pos = nn.Embedding(MAX_WORDS, dim)
        self.proj = nn.Sequential(nn.Linear(dim, dim), nn.GELU())

    def forward(self, ids: torch.Tensor) -> torch.Tensor:
        mask = (ids > 0).unsqueeze(-1).float()
        pos = self.pos(torch.arange(ids.shape[1], device=ids.device)).unsqueeze(0)
        e = (self.word(ids) + pos) * mask
        return self.proj(e.sum(1) / mask.sum(1).clamp(min=1.0))


class ActorNet(nn.Module):
    """(features, subgoal word ids, task word ids) → a chunk of ``chunk`` normalized actions."""

    def __init__(
        self,
        feat_dim: int,
        vocab: int,
        action_dim: int,
        chunk: int,
        hidden: int = 512,
        layers: int = 3,
        text_dim: int = 64,
        head: str = "regress",
        flow_steps: int = 10,
    ) -> None:
        super().__init__()
        self.chunk, self.action_dim = chunk, action_dim
        self.subgoal = TextBag(vocab, text_dim)
        self.task = TextBag(vocab, text_dim // 2)
        dims = [feat_dim + text_dim + text_dim // 2, *[hidden] * layers]
        blocks: list[nn.Module] = []
        for a, b in itertools.pairwise(dims):
            blocks += [nn.Linear(a, b), nn.LayerNorm(b), nn.GELU()]
        self.body = nn.Sequential(*blocks)
        if head == "flow":
            self.flow: FlowHead | None = FlowHead(hidden, chunk * action_dim, hidden, layers, flow_steps)
        elif head == "regress":
            self.flow = None
            self.head = nn.Linear(hidden, chunk * action_dim)
        else:
            raise ValueError(f"unknown head {head!r} (regress or flow)")

    def condition(self, feats: torch.Tensor, subgoal_ids: torch.Tensor, task_ids: torch.Tensor) -> torch.Tensor:
        """The request's embedding (B, hidden) that the head reads."""
        return self.body(torch.cat([feats, self.subgoal(subgoal_ids), self.task(task_ids)], dim=1))

    def forward(
        self, feats: torch.Tensor, subgoal_ids: torch.Tensor, task_ids: torch.Tensor, noise: torch.Tensor | None = None
    ) -> torch.Tensor:
        """A chunk (B, chunk, action_dim). A flow head integrates from ``noise`` (B, chunk * action_dim; standard
        normal when None)."""
        h = self.condition(feats, subgoal_ids, task_ids)
        if self.flow is None:
            return self.head(h).view(-1, self.chunk, self.action_dim)
        if noise is None:
            noise = torch.randn(len(h), self.chunk * self.action_dim)
        return self.flow.sample(h, noise).view(-1, self.chunk, self.action_dim)


class FlowHead(nn.Module):
    """A rectified flow from noise to a flattened chunk: ``v(x_t, t | h)`` with ``x_t = (1 - t) noise + t chunk``
    regressed onto ``chunk - noise`` (flow matching), sampled with ``steps`` Euler steps from ``t = 0`` to 1."""

    def __init__(self, cond_dim: int, out_dim: int, hidden: int, layers: int, steps: int) -> None:
        super().__init__()
        self.out_dim, self.steps = out_dim, int(steps)
        self.register_buffer("freqs", torch.pi * 2.0 ** torch.arange(8, dtype=torch.float32), persistent=False)
        dims = [cond_dim + out_dim + 16, *[hidden] * layers]
        blocks: list[nn.Module] = []
        for a, b in itertools.pairwise(dims):
            blocks += [nn.Linear(a, b), nn.LayerNorm(b), nn.GELU()]
        self.net = nn.Sequential(*blocks, nn.Linear(hidden, out_dim))

    def velocity(self, h: torch.Tensor, x: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        """The velocity at ``x`` (B, out_dim), time ``t`` (B, 1), given the request embedding ``h``."""
        angle = t * self.freqs
        return self.net(torch.cat([h, x, torch.sin(angle), torch.cos(angle)], dim=1))

    def loss(
        self, h: torch.Tensor, target: torch.Tensor, mask: torch.Tensor, noise: torch.Tensor | None = None, t: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Masked mean squared velocity error at one time per row (``mask``: 1 where a label exists); ``noise`` and
        ``t`` are drawn (standard normal, uniform) unless given."""
        noise = torch.randn_like(target) if noise is None else noise
        t = torch.rand(len(target), 1) if t is None else t
        v = self.velocity(h, (1 - t) * noise + t * target, t)
        return (((v - (target - noise)) ** 2) * mask).sum() / mask.sum().clamp(min=1.0)

    def sample(self, h: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """Integrate the flow from ``noise`` (B, out_dim) to a chunk."""
        x, dt = noise, 1.0 / self.steps
        for i in range(self.steps):
            x = x + dt * self.velocity(h, x, torch.full((len(x), 1), i * dt))
        return x
