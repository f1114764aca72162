"""The vision actor deployed: a ``learner=vision_actor`` checkpoint behind the Actor protocol, through ``actor=learned``.

It reads only the request's camera image(s), proprioception, subgoal text, index, chunks spent and task name;
``needs_world`` is false, and an observation holding anything else (an object or region pose) is refused, at
load time from the env's settings and again on every request (:func:`learning.vision.check_inputs`).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from engine import ConfigError, InfraFailure
from learning import features as F
from learning import vision as V
from learning.actor import LearnedActor, load_weights, to_chunk


class VisionActor(LearnedActor):
    """``act(request) -> (H, D)`` from camera pixels, proprioception and the subgoal text."""

    def __init__(self, net: Any, config: dict[str, Any], norm: dict[str, np.ndarray], horizon: int) -> None:
        super().__init__(net, config, norm, horizon)
        self.cameras = list(config["cameras"])

    @classmethod
    def from_checkpoint(cls, tensors: dict[str, Any], config: dict[str, Any], path: Path, *, horizon: int, env: Any) -> VisionActor:
        """Build the net of ``config`` with ``tensors``; refuse an env whose observations would carry object poses, and
        a perception trained on entity queries (its action head was never trained)."""
        if config.get("query", "subgoal") != "subgoal":
            raise ConfigError(
                str(path),
                f"query: {config['query']}: a perception (learner.query={config['query']}) has no trained action head",
                hint="train a policy on it: esk train learner=vision_policy learner.perception=PATH",
            )
        if env is not None:
            check_env(env, config)
        net = vision_net(config)
        return cls(net, config, load_weights(net, tensors, path if path.is_dir() else path.parent), horizon)

    def inputs(self, request: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(images, proprioception features, subgoal ids, task ids) for one request, batch of one."""
        obs = request.observation
        V.check_inputs(obs, self.state_keys, self.cameras, "actor.checkpoint")
        images = np.concatenate([V.crop(np.asarray(obs[c])[None], self.config["crop"]) for c in self.cameras], axis=1)
        text = request.subgoal.text if request.subgoal is not None else request.instruction
        state = {k: np.asarray(obs[k])[None] for k in self.state_keys}
        try:
            x = F.encode(state, self.state_keys, None, None, np.array([request.subgoal_index]), np.array([request.chunks_on_subgoal]))
        except KeyError as e:
            raise InfraFailure("actor_unavailable", f"vision actor: {e}") from None
        x = ((x - self.norm["f_mean"]) / self.norm["f_std"]).astype(np.float32)
        return images, x, self.vocab.ids(text, 8)[None], self.vocab.ids(request.task, 8)[None]

    def act(self, request: Any) -> np.ndarray:
        """A chunk of ``min(request.horizon, model chunk)`` actions, clipped to the action bounds."""
        import torch

        t0 = time.perf_counter()
        images, x, sub, task = self.inputs(request)
        with torch.no_grad():
            y, _ = self.net(torch.from_numpy(images), torch.from_numpy(x), torch.from_numpy(sub), torch.from_numpy(task))
        actions = to_chunk(y[0].numpy(), self.norm, request, self.horizon)
        self.seconds.append(time.perf_counter() - t0)
        return actions


def vision_net(config: dict[str, Any]) -> Any:
    """The vision network a checkpoint's config describes (weights not loaded)."""
    from learning.vision_model import VisionActorNet

    dims = {k: int(config[k]) for k in ("channels", "keypoints", "hidden", "text_dim")}
    dims["aux_dim"] = int(config.get("aux_dim", V.AUX_DIM))  # checkpoints from before `learner.target` estimate the object only
    return VisionActorNet(len(config["cameras"]), config["feat_dim"], len(config["vocab"]), config["action_dim"], config["chunk"], **dims)


def check_env(env: Any, config: dict[str, Any]) -> None:
    """The env must render the trained camera(s) at the trained size and keep object poses out of the observations."""
    size = int(config["image_shape"][0])
    if not getattr(env, "vision", False):
        raise ConfigError(
            "env.vision",
            "false, but the learned actor is a vision actor (it reads camera images)",
            hint=f"add env.vision=true env.image_size={size}",
        )
    if getattr(env, "prop_features", False):
        raise ConfigError(
            "env.prop_features",
            "true: the observations would carry object poses, which a vision actor must not see",
            hint="leave env.prop_features unset (false with vision)",
        )
    if int(getattr(env, "image_size", size)) != size:
        raise ConfigError(
            "env.image_size", f"{env.image_size}, but the actor was trained on {size}x{size} images", hint=f"env.image_size={size}"
        )
    missing = [c for c in config["cameras"] if c not in tuple(getattr(env, "cameras", ()))]
    if missing:
        raise ConfigError(
            "env.cameras", f"lacks {missing}, the camera(s) the actor was trained on", hint=f"env.cameras=[{','.join(config['cameras'])}]"
        )
