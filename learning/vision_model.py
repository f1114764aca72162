"""The vision actor's network: a small CNN whose feature maps are FiLM-conditioned on the subgoal text.

camera image (96×96 crop) → a strided conv, then three 3×3 convs (~19×19 maps; FiLM-modulated by the subgoal's words,
or with ``learner.query=entity`` by one entity's name, so "red box" and "blue box" attend to different pixels) →
spatial-softmax keypoints → with proprioception and the text embedding, an MLP that emits an action chunk. A second head reads the keypoints alone and predicts the pose of the subgoal's object
(world position and grasp-axis yaw), and optionally its target's position: an *auxiliary training target* (true
poses recorded at collection) that shapes the keypoints; its estimate is also fed to the action head. No pose is
ever an input.
"""

from __future__ import annotations

import torch
from torch import nn

from learning.model import TextBag
from learning.vision import AUX_DIM


class FiLMConv(nn.Module):
    """conv → GroupNorm → per-channel scale and shift from the text → ReLU."""

    def __init__(self, cin: int, cout: int, stride: int, text_dim: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, 3, stride=stride)
        self.norm = nn.GroupNorm(8, cout, affine=False)
        self.film = nn.Linear(text_dim, 2 * cout)
        nn.init.zeros_(self.film.weight)
        nn.init.zeros_(self.film.bias)

    def forward(self, x: torch.Tensor, text: torch.Tensor) -> torch.Tensor:
        gamma, beta = self.film(text).chunk(2, dim=1)
        h = self.norm(self.conv(x))
        return torch.relu(h * (1 + gamma[:, :, None, None]) + beta[:, :, None, None])


class SpatialSoftmax(nn.Module):
    """Per channel, the softmax-weighted mean (x, y) over the map: 2 numbers a keypoint, in [-1, 1]."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n, c, h, w = x.shape
        p = torch.softmax(x.reshape(n, c, h * w), dim=-1).reshape(n, c, h, w)
        ys = torch.linspace(-1, 1, h, device=x.device)
        xs = torch.linspace(-1, 1, w, device=x.device)
        return torch.cat([(p.sum(2) * xs).sum(-1), (p.sum(3) * ys).sum(-1)], dim=1)


class VisionActorNet(nn.Module):
    """(images (B, C·3, H, W) uint8, proprioception, subgoal ids, task ids) → (chunk (B, H, D), aux (B, aux_dim))."""

    def __init__(
        self,
        cameras: int,
        state_dim: int,
        vocab: int,
        action_dim: int,
        chunk: int,
        channels: int = 32,
        keypoints: int = 32,
        hidden: int = 512,
        text_dim: int = 64,
        aux_dim: int = AUX_DIM,
    ) -> None:
        super().__init__()
        self.chunk, self.action_dim = chunk, action_dim
        self.subgoal = TextBag(vocab, text_dim)
        self.task = TextBag(vocab, text_dim // 2)
        c = channels
        self.stem = nn.Sequential(nn.Conv2d(3 * cameras, c, 5, stride=2), nn.ReLU())
        self.films = nn.ModuleList([FiLMConv(c, c, 2, text_dim), FiLMConv(c, c, 1, text_dim), FiLMConv(c, c, 1, text_dim)])
        self.to_keypoints = nn.Conv2d(c, keypoints, 1)
        self.keypoints = SpatialSoftmax()
        body_in = 2 * keypoints + state_dim + text_dim + text_dim // 2
        self.aux = nn.Sequential(nn.Linear(2 * keypoints, hidden // 2), nn.GELU(), nn.Linear(hidden // 2, aux_dim))
        self.body = nn.Sequential(
            nn.Linear(body_in + aux_dim, hidden),
            nn.LayerNorm(hidden),
            nn.GELU(),
            nn.Linear(hidden, hidden),
            nn.LayerNorm(hidden),
            nn.GELU(),
        )
        self.head = nn.Linear(hidden, chunk * action_dim)

    def forward(
        self, images: torch.Tensor, state: torch.Tensor, subgoal_ids: torch.Tensor, task_ids: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        text = self.subgoal(subgoal_ids)
        x = self.stem(images.float() / 255.0 - 0.5)
        for layer in self.films:
            x = layer(x, text)
        kp = self.keypoints(self.to_keypoints(x))
        z = torch.cat([kp, state, text, self.task(task_ids)], dim=1)
        aux = self.aux(kp)  # from the pixels alone: no proprioception to read the answer off
        out = self.head(self.body(torch.cat([z, aux], dim=1)))
        return out.view(-1, self.chunk, self.action_dim), aux
