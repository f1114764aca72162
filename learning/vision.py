"""The vision actor's inputs and targets (numpy only; the same code runs in training and deployment).

Inputs of one sample = camera image(s) cropped to the workspace, proprioception (through
:func:`learning.features.encode` with no entity: a vision request has no pose to read), subgoal text, its
index and chunks spent, task name. Never an object or region pose: :func:`check_inputs` refuses an observation
that holds anything besides the proprioception and cameras the actor was trained on.

The auxiliary targets (:func:`aux_targets`) are the true pose of the subgoal's object, and optionally its target's
position, read from the ``privileged.*`` columns a vision collection records: training targets only.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from engine import ConfigError

#: Auxiliary outputs: the object's position (3, metres, world frame), sin/cos of 2· and 4· its grasp-axis yaw; with
#: ``learner.target``, TARGET_DIM more: the position of the subgoal's target (``carry red_box to green_zone``: the zone).
AUX_DIM = 7
TARGET_DIM = 3


def crop(frames: np.ndarray, box: Sequence[int], margin: int = 0) -> np.ndarray:
    """``frames`` (N, H, W, 3) → (N, 3, h + 2·margin, w + 2·margin) uint8, the ``box`` = (top, left, h, w) region
    grown by ``margin`` pixels a side (edge pixels repeated where it leaves the image): the room random shifts use."""
    top, left, h, w = (int(v) for v in box)
    n, height, width = frames.shape[0], frames.shape[1], frames.shape[2]
    rows = np.clip(np.arange(top - margin, top + h + margin), 0, height - 1)
    cols = np.clip(np.arange(left - margin, left + w + margin), 0, width - 1)
    out = frames[:, rows][:, :, cols]
    return np.ascontiguousarray(out.transpose(0, 3, 1, 2)).reshape(n, -1, h + 2 * margin, w + 2 * margin)


def hand_yaw(rmat: np.ndarray) -> np.ndarray:
    """Yaw of the pinch site from its rotation matrices (N, 9), as :func:`learning.features.encode` computes it."""
    r = np.asarray(rmat, dtype=np.float64).reshape(-1, 9)
    return np.arctan2(r[:, 3], r[:, 0])


def aux_targets(position: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(N, 7): the object's position (world frame, metres) and sin/cos of 2·, 4·its grasp-axis yaw (π- and π/2-periodic).

    Absolute, not relative to the hand: the camera is fixed, so where the object is follows from the pixels alone,
    whatever state the arm is in. Relative targets let the network read them off the proprioception of the expert's
    trajectories (which head for the object), which fails as soon as the learned policy leaves them.
    """
    d = np.asarray(yaw, dtype=np.float64).reshape(-1)
    pos = np.asarray(position, dtype=np.float64).reshape(-1, 3)
    return np.concatenate([pos, np.stack([np.sin(2 * d), np.cos(2 * d), np.sin(4 * d), np.cos(4 * d)], axis=1)], axis=1).astype(np.float32)


def check_inputs(observation: Mapping[str, np.ndarray], state_keys: Sequence[str], cameras: Sequence[str], where: str) -> None:
    """Refuse an observation with anything besides the trained proprioception and cameras (object poses above all)."""
    extra = sorted(set(observation) - set(state_keys) - set(cameras))
    if extra:
        raise ConfigError(
            where,
            f"observation: holds {extra[:3]} besides proprioception and cameras; a vision actor must not see object poses",
            hint="run it with env.vision=true and env.prop_features unset (or false)",
        )
    missing = [c for c in cameras if c not in observation]
    if missing:
        raise ConfigError(where, f"observation: lacks the camera(s) {missing}", hint="add env.vision=true")
