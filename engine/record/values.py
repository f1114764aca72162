"""Turning artifact values into small summaries (for context) and JSON (for traces), arrays by reference."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from enum import Enum
from typing import Any

from engine.lazy import np

#: Arrays with at most this many elements are shown inline in summaries.
SUMMARY_INLINE = 8
#: Longest string kept in a summary.
SUMMARY_STR = 160


def summarize(value: Any, depth: int = 0) -> Any:
    """A small JSON-able description of ``value``: never a large array, never an unbounded list."""
    cls = type(value)
    if cls is int or cls is bool or value is None:  # the common plain values first: a store write summarizes every value
        return value
    if cls is str:
        return _cut(value)
    if cls is dict:
        return {str(k): summarize(v, depth + 1) for k, v in list(value.items())[:16]} if depth < 2 else "dict"
    method = getattr(value, "summary", None)
    if callable(method) and not isinstance(value, type):
        return method()
    if value is None or isinstance(value, bool | int):
        return value
    if isinstance(value, float):
        return round(value, 4) if math.isfinite(value) else str(value)
    if isinstance(value, str):
        return _cut(value)
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, np.ndarray | np.generic):
        return _summarize_array(np.asarray(value))
    if depth >= 2:
        return type(value).__name__
    if dataclasses.is_dataclass(value):
        return {f.name: summarize(getattr(value, f.name), depth + 1) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {str(k): summarize(v, depth + 1) for k, v in list(value.items())[:16]}
    if isinstance(value, list | tuple):
        if len(value) > SUMMARY_INLINE:
            return f"{type(value).__name__}[{len(value)}]"
        return [summarize(v, depth + 1) for v in value]
    return type(value).__name__


def _cut(text: str) -> str:
    """``text``, cut to :data:`SUMMARY_STR` characters."""
    return text if len(text) <= SUMMARY_STR else text[: SUMMARY_STR - 1] + "…"


def _summarize_array(a: np.ndarray) -> Any:
    if a.ndim == 0:
        return summarize(a.item())
    if a.size <= SUMMARY_INLINE and a.dtype.kind in "fiub":
        return [summarize(x) for x in a.ravel().tolist()]
    return f"array{list(a.shape)}:{a.dtype}"


def encode(value: Any, store_array: Callable[[np.ndarray], dict[str, Any]] | None, inline_max: int) -> Any:
    """JSON form of ``value``; arrays above ``inline_max`` elements go through ``store_array`` (a reference)."""
    if isinstance(value, np.ndarray):
        if value.size <= inline_max or store_array is None:
            return {"__array__": value.tolist(), "dtype": value.dtype.str, "shape": list(value.shape)}
        return store_array(value)
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, dict):
        return {str(k): encode(v, store_array, inline_max) for k, v in value.items()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out: dict[str, Any] = {"__type__": type(value).__name__}
        for f in dataclasses.fields(value):
            out[f.name] = encode(getattr(value, f.name), store_array, inline_max)
        return out
    if isinstance(value, Enum):
        return value.value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Mapping):
        return {str(k): encode(v, store_array, inline_max) for k, v in value.items()}
    if isinstance(value, list | tuple | set | frozenset):
        return [encode(v, store_array, inline_max) for v in value]
    return {"__repr__": repr(value)[:SUMMARY_STR]}


def decode(data: Any, load: Callable[[dict[str, Any]], np.ndarray] | None = None) -> Any:
    """Inverse of :func:`encode` up to types: dataclasses come back as dicts, arrays as numpy arrays
    (references are resolved with ``load``; without it they stay references)."""
    if isinstance(data, list):
        return [decode(v, load) for v in data]
    if not isinstance(data, dict):
        return data
    if "__array__" in data:
        return np.asarray(data["__array__"], dtype=data["dtype"]).reshape(data["shape"])
    if "__array_ref__" in data:
        return data if load is None else load(data)
    return {k: decode(v, load) for k, v in data.items()}
