"""The small torch models of the agentic layer: an MLP classifier over encoded inputs, and a GRU over token sequences.

The verifier's net also reads the subgoal text through the actor's :class:`~learning.model.TextBag` (trained here
from scratch); the scheduler's net reads the structured encoding of Ψ only — a feature row (:class:`Classifier`) or
Ψ's token sequence (:class:`SeqClassifier`, ``learner.model=gru``). All emit logits over their classes (verdicts;
the loop's decision labels).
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


class SeqClassifier(nn.Module):
    """``token ids → logits``: embedding, a GRU over the sequence, LayerNorm + linear on its state after the last token."""

    def __init__(self, vocab: int, classes: int, hidden: int = 128, emb: int = 32) -> None:
        super().__init__()
        self.emb = nn.Embedding(vocab, emb, padding_idx=0)
        self.gru = nn.GRU(emb, hidden, batch_first=True)
        self.head = nn.Sequential(nn.LayerNorm(hidden), nn.Linear(hidden, classes))

    def forward(self, ids: torch.Tensor) -> torch.Tensor:
        lengths = (ids > 0).sum(1).clamp(min=1)
        out, _ = self.gru(self.emb(ids[:, : int(lengths.max())]))  # rows are padded at the end: drop the all-pad tail
        return self.head(out[torch.arange(len(ids)), lengths - 1])


class ImageClassifier(Classifier):
    """``(features, word ids, camera image) → logits``: a small CNN (3 strided convs) whose feature maps become
    keypoints (spatial softmax: where each map is brightest, 2 numbers per channel), concatenated with the
    features and the subgoal's words, then the MLP of :class:`Classifier`."""

    def __init__(
        self, feat_dim: int, classes: int, hidden: int = 128, layers: int = 2, vocab: int = 0, text_dim: int = 32, channels: int = 32
    ) -> None:
        super().__init__(feat_dim + 2 * channels, classes, hidden=hidden, layers=layers, vocab=vocab, text_dim=text_dim)
        self.conv = nn.Sequential(
            nn.Conv2d(3, 16, 5, stride=2),
            nn.GELU(),
            nn.Conv2d(16, channels, 3, stride=2),
            nn.GELU(),
            nn.Conv2d(channels, channels, 3, stride=1),
        )

    def keypoints(self, image: torch.Tensor) -> torch.Tensor:
        """(B, H, W, 3) uint8 → (B, 2·channels) expected (x, y) in [-1, 1] of each feature map's softmax."""
        f = self.conv(image.permute(0, 3, 1, 2).float() / 255.0)
        b, c, h, w = f.shape
        p = torch.softmax(f.reshape(b, c, h * w), dim=-1).reshape(b, c, h, w)
        ys = torch.linspace(-1, 1, h, device=f.device)
        xs = torch.linspace(-1, 1, w, device=f.device)
        return torch.cat([(p.sum(2) * xs).sum(-1), (p.sum(3) * ys).sum(-1)], dim=1)

    def forward(self, feats: torch.Tensor, ids: torch.Tensor | None = None, image: torch.Tensor | None = None) -> torch.Tensor:
        if image is None:
            raise ValueError("the image verifier needs the camera image")
        return super().forward(torch.cat([feats, self.keypoints(image)], dim=1), ids)
