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
    """(features, subgoal word ids, task word ids) → a chunk of ``chunk`` normalized actions.

    With ``modes`` > 1 it proposes that many chunks and scores them, and acts with the best-scored one: a grasp
    that may be upright, leaning or preceded by a drag is several answers, whose average is none of them."""

    def __init__(
        self,
        feat_dim: int,
        vocab: int,
        action_dim: int,
        chunk: int,
        hidden: int = 512,
        layers: int = 3,
        text_dim: int = 64,
        modes: int = 1,
    ) -> None:
        super().__init__()
        self.chunk, self.action_dim, self.modes = chunk, action_dim, modes
        self.subgoal = TextBag(vocab, text_dim)
        self.task = TextBag(vocab, text_dim // 2)
        dims = [feat_dim + text_dim + text_dim // 2, *[hidden] * layers]
        blocks: list[nn.Module] = []
        for a, b in itertools.pairwise(dims):
            blocks += [nn.Linear(a, b), nn.LayerNorm(b), nn.GELU()]
        self.body = nn.Sequential(*blocks)
        self.head = nn.Linear(hidden, modes * chunk * action_dim)
        self.choice = nn.Linear(hidden, modes) if modes > 1 else None

    def hypotheses(
        self, feats: torch.Tensor, subgoal_ids: torch.Tensor, task_ids: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Every mode's chunk (B, modes, chunk, action_dim) and the logits of choosing each (None with one mode)."""
        x = torch.cat([feats, self.subgoal(subgoal_ids), self.task(task_ids)], dim=1)
        h = self.body(x)
        chunks = self.head(h).view(-1, self.modes, self.chunk, self.action_dim)
        return chunks, None if self.choice is None else self.choice(h)

    def forward(self, feats: torch.Tensor, subgoal_ids: torch.Tensor, task_ids: torch.Tensor) -> torch.Tensor:
        chunks, logits = self.hypotheses(feats, subgoal_ids, task_ids)
        if logits is None:
            return chunks[:, 0]
        return chunks[torch.arange(len(chunks)), logits.argmax(1)]  # the most likely mode's chunk
