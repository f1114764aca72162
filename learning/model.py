"""The features actor's network: an MLP over request features, conditioned on the subgoal text, emitting a chunk.

The text encoder is trained here from scratch (no downloaded weights): word embeddings plus position
embeddings, averaged over the subgoal's words, and a second bag over the task name's words.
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
    """(features, subgoal word ids, task word ids) → a chunk of ``chunk`` normalized actions (and, with ``goal``
    outputs, a normalized hand goal: :mod:`learning.goal`)."""

    def __init__(
        self,
        feat_dim: int,
        vocab: int,
        action_dim: int,
        chunk: int,
        hidden: int = 512,
        layers: int = 3,
        text_dim: int = 64,
        goal: int = 0,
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
        self.head = nn.Linear(hidden, chunk * action_dim + goal)

    def forward(self, feats: torch.Tensor, subgoal_ids: torch.Tensor, task_ids: torch.Tensor) -> torch.Tensor:
        return self.heads(feats, subgoal_ids, task_ids)[0]

    def heads(self, feats: torch.Tensor, subgoal_ids: torch.Tensor, task_ids: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(chunk (B, chunk, action_dim), goal (B, goal))."""
        x = torch.cat([feats, self.subgoal(subgoal_ids), self.task(task_ids)], dim=1)
        y = self.head(self.body(x))
        n = self.chunk * self.action_dim
        return y[:, :n].reshape(-1, self.chunk, self.action_dim), y[:, n:]
