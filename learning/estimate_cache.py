"""A vision perception's estimates of dataset episodes, kept on disk (``learner.estimate_cache=DIR``).

Training a vision policy's head estimates every frame of its dataset with the frozen perception: most of the run
on the suite's datasets (1,350 s of 1,530 for 2,100 episodes). A dataset grown by a DAgger round, or a head
retrained with other settings, holds the same episodes again; with a cache only the new ones are estimated.

An entry is one episode's estimates, a ``.npz`` (read with ``allow_pickle=False``) under the perception's digest (a
hash of its weights and config), named by the episode's digest: its length, task, subgoal texts, proprioception and
actions (the trajectory the camera frames were rendered from), the dataset's video settings and the memory names
whose estimates are the first frame's. Nothing of a
dataset's episode index goes into the name, so the same episode found in two datasets is estimated once. An entry
that cannot be read, or whose length is not the episode's, is estimated again and overwritten.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

#: Arrays of one entry: the object's position (n, 3) and yaw (n,), the target's position (n, 3).
FIELDS = ("position", "yaw", "target")


def digest_of(tensors: dict[str, Any], config: dict[str, Any]) -> str:
    """A perception's digest: sha256 over its config and every tensor's name, shape and bytes."""
    h = hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode())
    for name in sorted(tensors):
        a = np.ascontiguousarray(np.asarray(tensors[name].numpy() if hasattr(tensors[name], "numpy") else tensors[name]))
        h.update(f"{name}:{a.dtype}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()[:20]


class EstimateCache:
    """Entries of one perception under ``root/<perception digest>/``."""

    def __init__(self, root: str | Path, perception_digest: str) -> None:
        self.dir = Path(root).expanduser() / perception_digest
        self.dir.mkdir(parents=True, exist_ok=True)
        self.hits = 0

    @staticmethod
    def episode_key(
        info: dict[str, Any],
        task: str | None,
        lo: int,
        hi: int,
        columns: dict[str, np.ndarray],
        subgoals: list[str],
        remembered: Sequence[str] = (),
    ) -> str:
        """The digest of one episode (dataset rows ``lo:hi`` of ``columns``, whole-dataset arrays; ``subgoals``, each
        row's subgoal text), its task, the dataset's video settings (``info``: its meta/info.json) and the names whose
        estimate is the episode's first frame's (``remembered``: memory names; none leaves the digest as it was)."""
        videos = {k: f for k, f in info["features"].items() if f.get("dtype") == "video"}
        h = hashlib.sha256(json.dumps([hi - lo, task, videos], sort_keys=True, default=str).encode())
        if remembered:
            h.update(json.dumps(sorted(remembered)).encode())
        h.update("\n".join(subgoals[lo:hi]).encode())
        for name in sorted(columns):
            h.update(np.ascontiguousarray(columns[name][lo:hi]).tobytes())
        return h.hexdigest()[:32]

    def get(self, key: str, n: int) -> tuple[np.ndarray, ...] | None:
        """An entry's arrays if it is there, readable and ``n`` frames long."""
        path = self.dir / f"{key}.npz"
        if not path.exists():
            return None
        try:
            with np.load(path, allow_pickle=False) as z:
                arrays = tuple(np.asarray(z[f]) for f in FIELDS)
        except (OSError, ValueError, KeyError):
            return None
        if any(len(a) != n for a in arrays):
            return None
        self.hits += 1
        return arrays

    def put(self, key: str, arrays: tuple[np.ndarray, ...]) -> None:
        """Write an entry atomically (a reader never sees half a file)."""
        path = self.dir / f"{key}.npz"
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        with open(tmp, "wb") as f:
            np.savez(f, **dict(zip(FIELDS, arrays)))
        os.replace(tmp, path)
