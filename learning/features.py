"""What the features actor computes from a request (numpy only; the same code runs in training and deployment).

Input of one sample = the request an actor gets: observation (proprioception and the readings of the entities
the plan names), active subgoal text, its index, chunks spent, task name, plan. The numbers:

- proprioception (``state_keys`` of the dataset, in order) and the hand's yaw as π- and π/2-periodic terms;
- for the subgoal's *object* and *target* (its first and second argument; a subgoal without arguments, such as
  ``retreat``, acts on the object the plan last named): position relative to the pinch site and absolute,
  xy distance, yaw relative to the hand (periodic terms), linear velocity, a present flag, a region flag and
  the region's half extents;
- target minus object; the subgoal's index and chunks spent (scaled).

No privileged state: only what is in the request. A vision request (no pose keys) leaves the entity slots empty.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence

import numpy as np

from engine import Subgoal

#: Numbers per entity slot.
SLOT = 19
EXTRA = 4 + 3 + 2


def words(text: str) -> list[str]:
    """Tokens of a subgoal text or task name: lower-case words, ``red_box`` → ``red``, ``box``."""
    return [w for w in re.split(r"[\s_/]+", str(text).lower()) if w]


def roles(subgoal: str | None, plan: Sequence[str], index: int) -> tuple[str | None, str | None]:
    """(object, target) a subgoal acts on; an argument-less subgoal takes the object the plan last named before it."""
    if not subgoal:
        return None, None
    sub = Subgoal.parse(subgoal)
    obj, target = sub.object, sub.target
    if obj is None:
        for text in reversed(list(plan[: max(index, 0)])):
            prev = Subgoal.parse(text)
            if prev.object is not None:
                obj = prev.object
                break
    return obj, target


def task_roles(plan: Sequence[str]) -> tuple[str | None, str | None]:
    """(object, target) for whole-task conditioning: the plan's first object and its last destination."""
    subs = [Subgoal.parse(t) for t in plan]
    obj = next((s.object for s in subs if s.object is not None), None)
    target = next((s.target for s in reversed(subs) if s.target is not None), None)
    return obj, target


def _yaw_of_quat(q: np.ndarray) -> np.ndarray:
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def _periodic(angle: np.ndarray) -> np.ndarray:
    return np.stack([np.sin(2 * angle), np.cos(2 * angle), np.sin(4 * angle), np.cos(4 * angle)], axis=1)


def _slot(obs: Mapping[str, np.ndarray], name: str | None, pinch: np.ndarray, hand_yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One entity's numbers (N, SLOT) and its position (N, 3) (zeros when absent)."""
    n = len(pinch)
    out = np.zeros((n, SLOT), dtype=np.float64)
    pos = np.zeros((n, 3))
    if name is None:
        return out, pos
    if f"{name}/position" in obs:
        pos = np.asarray(obs[f"{name}/position"], dtype=np.float64).reshape(n, 3)
        quat = obs.get(f"{name}/orientation")
        yaw = _yaw_of_quat(np.asarray(quat, dtype=np.float64).reshape(n, 4)) - hand_yaw if quat is not None else np.zeros(n)
        vel = np.asarray(obs.get(f"{name}/linear_velocity", np.zeros((n, 3))), dtype=np.float64).reshape(n, 3)
        half = np.zeros((n, 3))
        region = 0.0
    elif f"{name}/center" in obs:
        pos = np.asarray(obs[f"{name}/center"], dtype=np.float64).reshape(n, 3)
        yaw, vel = np.zeros(n), np.zeros((n, 3))
        half = np.asarray(obs[f"{name}/half"], dtype=np.float64).reshape(n, 3)
        region = 1.0
    else:
        return out, pos
    rel = pos - pinch
    out[:, 0:3] = rel
    out[:, 3:6] = pos
    out[:, 6] = np.linalg.norm(rel[:, :2], axis=1)
    out[:, 7:11] = _periodic(yaw) if f"{name}/position" in obs else 0.0
    out[:, 11:14] = vel
    out[:, 14] = 1.0
    out[:, 15] = region
    out[:, 16:19] = half
    return out, pos


def encode(
    obs: Mapping[str, np.ndarray],
    state_keys: Sequence[str],
    obj: str | None,
    target: str | None,
    subgoal_index: np.ndarray,
    chunks_on_subgoal: np.ndarray,
) -> np.ndarray:
    """Feature rows (N, F) for N observations that share one subgoal (arrays with a leading batch axis)."""
    n = len(np.asarray(subgoal_index).reshape(-1))
    missing = [k for k in state_keys if k not in obs]
    if missing:
        raise KeyError(f"the observation lacks {missing[:3]} (the actor was trained on another robot or env)")
    state = (
        np.concatenate([np.asarray(obs[k], dtype=np.float64).reshape(n, -1) for k in state_keys], axis=1)
        if state_keys
        else np.zeros((n, 0))
    )
    pinch = np.asarray(obs.get("jaco_arm/jaco_hand/pinch_site_pos", np.zeros((n, 3))), dtype=np.float64).reshape(n, 3)
    rmat = obs.get("jaco_arm/jaco_hand/pinch_site_rmat")
    hand_yaw = np.zeros(n) if rmat is None else np.arctan2(np.asarray(rmat).reshape(n, 9)[:, 3], np.asarray(rmat).reshape(n, 9)[:, 0])
    o, opos = _slot(obs, obj, pinch, hand_yaw)
    t, tpos = _slot(obs, target, pinch, hand_yaw)
    diff = (tpos - opos) * (o[:, 14:15] * t[:, 14:15])
    extra = np.concatenate(
        [
            _periodic(hand_yaw),
            diff,
            np.asarray(subgoal_index, dtype=np.float64).reshape(n, 1) / 10.0,
            np.asarray(chunks_on_subgoal, dtype=np.float64).reshape(n, 1) / 10.0,
        ],
        axis=1,
    )
    return np.concatenate([state, o, t, extra], axis=1).astype(np.float32)


def anchor_offset(feats: np.ndarray, frame: str = "pinch") -> np.ndarray:
    """(N, 3) where the subgoal is about, relative to the pinch site, read back from feature rows: its target where it
    names one (``carry brick to pedestal``: the pedestal), else its object, else zeros. With ``frame="object"``
    (:data:`learning.goal.FRAMES`) a subgoal that names both (carry, lower: the object is in the hand) is about its
    target relative to the object instead: the pinch goal then moves the object, not the hand, to where it goes."""
    base = feats.shape[1] - 2 * SLOT - EXTRA
    o, t = feats[:, base : base + SLOT], feats[:, base + SLOT : base + 2 * SLOT]
    # the presence flags are 0 or 1, read with a margin: rows that went through a float32 normalization and back
    # come back a few ulp off (the actors read their anchor from the raw rows)
    has_o, has_t = o[:, 14:15] > 0.5, t[:, 14:15] > 0.5
    target = t[:, 0:3] - o[:, 0:3] * has_o if frame == "object" else t[:, 0:3]
    return np.where(has_t, target, np.where(has_o, o[:, 0:3], 0.0))


def feature_dim(state_dim: int) -> int:
    """Length of a feature row."""
    return state_dim + 2 * SLOT + EXTRA


class Vocab:
    """Words of subgoal texts and task names → ids (0 pads, 1 is unknown), built from the training data."""

    def __init__(self, tokens: Sequence[str]) -> None:
        self.tokens = ["<pad>", "<unk>", *sorted(set(tokens) - {"<pad>", "<unk>"})]
        self._ids = {w: i for i, w in enumerate(self.tokens)}

    def ids(self, text: str | None, length: int) -> np.ndarray:
        """Token ids of ``text``, padded or cut to ``length``."""
        out = np.zeros(length, dtype=np.int64)
        for i, w in enumerate(words(text or "")[:length]):
            out[i] = self._ids.get(w, 1)
        return out
