"""Training samples from a dataset: each frame's request → features, and its chunk label cut at the subgoal boundary.

Frames whose action is no label (``action.label`` false: a DAgger learner's chunk) are never a sample, and a
label stops where they start.

A frame's request is rebuilt from its own columns (``observation.features.*``, the task string = subgoal text,
``request.*``), never from privileged state, and turned into numbers by :mod:`learning.features` — the code
the deployed actor runs on a live request.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import numpy as np

from learning import features as F
from learning.lerobot import FEATURE_PREFIX, LeRobotDataset


@dataclass
class Samples:
    """Arrays over frames (one row per frame)."""

    feats: np.ndarray  # (N, F) float32
    subgoal_ids: np.ndarray  # (N, MAX_WORDS) int64
    task_ids: np.ndarray  # (N, MAX_WORDS) int64
    actions: np.ndarray  # (N, D) float32
    segment_end: np.ndarray  # (N,) exclusive end row of the frame's subgoal segment (labels stop there)
    episode: np.ndarray  # (N,) episode index
    labelled: np.ndarray  # (N,) bool: the frame's action is a label (only those rows are samples)

    def rows(self, episodes: np.ndarray) -> np.ndarray:
        """The sample rows of ``episodes``: their frames whose action is a label."""
        return np.flatnonzero(np.isin(self.episode, episodes) & self.labelled)


def segment_ends(episode: np.ndarray, segment: np.ndarray, labelled: np.ndarray | None = None) -> np.ndarray:
    """For every frame, the first row after its (episode, subgoal segment, labelled) run: chunk labels never cross it."""
    n = len(episode)
    labelled = np.ones(n, dtype=bool) if labelled is None else labelled
    end = np.empty(n, dtype=np.int64)
    nxt = n
    for t in range(n - 1, -1, -1):
        if t < n - 1 and (episode[t] != episode[t + 1] or segment[t] != segment[t + 1] or labelled[t] != labelled[t + 1]):
            nxt = t + 1
        end[t] = nxt
    return end


def chunk_labels(actions: np.ndarray, segment_end: np.ndarray, rows: np.ndarray, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """Labels (B, H, D) = the next ``horizon`` executed actions from each row, and a mask that is 0 past the segment's end."""
    idx = rows[:, None] + np.arange(horizon)[None, :]
    mask = idx < segment_end[rows][:, None]
    return actions[np.minimum(idx, len(actions) - 1)], mask


def request_rows(ds: LeRobotDataset) -> dict[str, Any]:
    """Per-frame request fields as arrays/lists (the columns a sample is built from)."""
    f = ds.frames
    return {
        "subgoal": [ds.tasks[i] for i in f.column("task_index").to_numpy()],
        "subgoal_index": f.column("request.subgoal_index").to_numpy(),
        "chunks_on_subgoal": f.column("request.chunks_on_subgoal").to_numpy(),
        "task": f.column("request.task").to_pylist(),
        "plan": f.column("request.plan").to_pylist(),
    }


def build_samples(
    ds: LeRobotDataset,
    state_keys: list[str],
    vocab: F.Vocab,
    conditioning: str = "subgoal",
    object_readings: dict[str, np.ndarray] | None = None,
    target_readings: dict[str, np.ndarray] | None = None,
) -> Samples:
    """Features for every frame, computed in groups of frames that share (task, plan, subgoal).

    ``conditioning="task"`` builds the *w/o Subtask* ablation's samples: the text is the instruction, and
    neither the subgoal, its index nor the chunks spent on it are shown (what the loop's ``conditioning: task``
    gives an actor).

    ``object_readings`` (``position`` (N, 3), ``orientation`` (N, 4), one row per frame) fill the subgoal object's
    slot where the observations have none: the vision policy's estimates from pixels (:mod:`learning.vision_policy`);
    ``target_readings`` likewise the subgoal target's slot.
    """
    req = request_rows(ds)
    if conditioning == "task":
        req["subgoal"] = ds.frames.column("request.instruction").to_pylist()
        req["subgoal_index"] = np.full(ds.frames.num_rows, -1, dtype=np.int64)
        req["chunks_on_subgoal"] = np.zeros(ds.frames.num_rows, dtype=np.int64)
    n = ds.frames.num_rows
    keys = [k[len(FEATURE_PREFIX) :] for k in ds.info["features"] if k.startswith(FEATURE_PREFIX)]
    cols = {k: ds.column(FEATURE_PREFIX + k) for k in keys}
    feats = np.zeros((n, F.feature_dim(sum(ds.info["features"][FEATURE_PREFIX + k]["shape"][0] for k in state_keys))), dtype=np.float32)
    groups: dict[tuple[str, str, str, int], list[int]] = {}
    for i, key in enumerate(zip(req["task"], req["plan"], req["subgoal"], req["subgoal_index"].tolist())):
        groups.setdefault(key, []).append(i)
    for (task, plan, subgoal, index), rows in groups.items():
        r = np.asarray(rows)
        obs = {k: v[r] for k, v in cols.items() if not np.isnan(v[r[0]]).any()}
        obj, target = F.task_roles(json.loads(plan)) if conditioning == "task" else F.roles(subgoal, json.loads(plan), index)
        if object_readings is not None and obj is not None:
            obs.update({f"{obj}/{k}": v[r] for k, v in object_readings.items()})
        if target_readings is not None and target is not None:
            obs.update({f"{target}/{k}": v[r] for k, v in target_readings.items()})
        feats[r] = F.encode(obs, state_keys, obj, target, req["subgoal_index"][r], req["chunks_on_subgoal"][r])
    subgoal_ids = np.stack([vocab.ids(s, 8) for s in req["subgoal"]]) if n else np.zeros((0, 8), np.int64)
    task_ids = np.stack([vocab.ids(t, 8) for t in req["task"]]) if n else np.zeros((0, 8), np.int64)
    episode = ds.frames.column("episode_index").to_numpy()
    segment = ds.frames.column("subgoal.segment").to_numpy()
    actions = ds.column("action")
    labelled = ds.labels()
    return Samples(feats, subgoal_ids, task_ids, actions, segment_ends(episode, segment, labelled), episode, labelled)
