"""Our observation → an OpenPI observation, and an OpenPI reply → our action chunk, as the config declares."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from remote.params import ActionMap, ObservationMap


def is_image(value: Any) -> bool:
    """A camera image: ``uint8`` with three dims."""
    return isinstance(value, np.ndarray) and value.dtype == np.uint8 and value.ndim == 3


def resize(image: np.ndarray, size: int | None) -> np.ndarray:
    """Nearest-neighbour resize to ``size`` × ``size`` (cheap; a VLA's own transforms do the rest)."""
    if size is None or image.shape[:2] == (size, size):
        return image
    rows = (np.arange(size) * image.shape[0] / size).astype(int)
    cols = (np.arange(size) * image.shape[1] / size).astype(int)
    return np.ascontiguousarray(image[rows][:, cols])


def map_observation(data: Mapping[str, Any], spec: ObservationMap, prompt: str) -> dict[str, Any]:
    """Images by their OpenPI keys, the concatenated state vector, the prompt and any pass-through keys."""
    out: dict[str, Any] = {}
    for key, camera in spec.images.items():
        if camera in data and is_image(data[camera]):
            out[key] = resize(data[camera], spec.image_size)
    if spec.state is not None:
        names = spec.state_features if spec.state_features is not None else sorted(k for k, v in data.items() if not is_image(v))
        missing = [n for n in names if n not in data]
        if missing:
            raise KeyError(f"actor.observation.state_features names {missing}, which the observation lacks")
        parts = [np.asarray(data[n], dtype=np.float64).ravel() for n in names]
        out[spec.state] = (np.concatenate(parts) if parts else np.zeros(0)).astype(np.float32)
    out[spec.prompt] = prompt
    for ours, theirs in spec.extra.items():
        if ours in data:
            out[theirs] = data[ours]
    return out


def map_actions(reply: Mapping[str, Any], spec: ActionMap, horizon: int) -> np.ndarray:
    """The first ``horizon`` rows of the reply's actions, with the declared columns; ``ValueError`` if unusable.

    A width that does not fit the declared columns is passed on unchanged: ``R_act`` then blocks the chunk
    (``chunk_schema``) and the trace says so.
    """
    actions = reply.get(spec.key)
    if not isinstance(actions, np.ndarray) or actions.ndim != 2 or actions.dtype.kind not in "biuf":
        raise ValueError(f"reply key '{spec.key}' is not a numeric (H, D) array: {_describe(actions)}")
    actions = actions[:horizon].astype(np.float64)
    if spec.dims is not None and actions.shape[1] > max(spec.dims, default=-1):
        actions = actions[:, spec.dims]
    return actions


def _describe(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"array {value.dtype}{list(value.shape)}"
    return type(value).__name__
