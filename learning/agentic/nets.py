"""The small torch models of the agentic layer: an MLP classifier over encoded inputs.

The verifier's net also reads the subgoal text through the actor's :class:`~learning.model.TextBag` (trained here
from scratch); the scheduler's net reads the structured encoding of Ψ only. Both emit logits over their classes
(verdicts; the loop's decision labels).
"""

from __future__ import annotations

import itertools

import torch
from torch import nn

from learning.model import TextBag


class Classifier(nn.Module):
    """``(features[, word ids]) → logits``: LayerNorm-GELU MLP, optionally conditioned on a bag of words."""

    def __init__(self, feat_dim: int, classes: int, hidden: int = 128, layers: int = 2, vocab: int = 0, text_dim: int = 32) -> None:
        super().__init__()
        self.text = TextBag(vocab, text_dim) if vocab else None
        dims = [feat_dim + (text_dim if vocab else 0), *[hidden] * layers]
        blocks: list[nn.Module] = []
        for a, b in itertools.pairwise(dims):
            blocks += [nn.Linear(a, b), nn.LayerNorm(b), nn.GELU()]
        self.body = nn.Sequential(*blocks)
        self.head = nn.Linear(dims[-1], classes)

    def forward(self, feats: torch.Tensor, ids: torch.Tensor | None = None) -> torch.Tensor:
        x = feats if self.text is None or ids is None else torch.cat([feats, self.text(ids)], dim=1)
        return self.head(self.body(x))


def masked_logits(logits: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Logits with the labels outside ``mask`` (the admissible set) at -inf; a row with an empty mask stays as it is."""
    keep = mask | ~mask.any(dim=-1, keepdim=True)
    return logits.masked_fill(~keep, float("-inf"))
