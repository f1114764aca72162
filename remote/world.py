"""Privileged simulator state as an extra observation key (``esk/world``), for servers that plan on it.

A policy server has no simulator state of its own; a scripted expert behind ``esk serve`` needs the same
snapshot the in-process expert gets (``env.world()``). The snapshot is a tree of a few known value types
(:class:`envs.world.WorldState` and its parts, the toy world's), sent as plain msgpack maps tagged with the
type's name. Decoding builds only the types listed here — never an arbitrary class from the network.
"""

from __future__ import annotations

import dataclasses
import importlib
from typing import Any

import numpy as np

#: name on the wire -> (module, class): the only types a received world may contain.
WORLD_TYPES = {
    "WorldState": ("envs.world", "WorldState"),
    "Body": ("envs.world", "Body"),
    "Region": ("envs.world", "Region"),
    "Shape": ("envs.world", "Shape"),
    "ToyWorld": ("engine.testing.doubles", "ToyWorld"),
    "ToyRegion": ("engine.testing.doubles", "ToyRegion"),
}
TYPE, TUPLE, FROZENSET = "__esk_type__", "__tuple__", "__frozenset__"


def _known(obj: Any) -> str | None:
    cls = type(obj)
    spec = WORLD_TYPES.get(cls.__name__)
    return cls.__name__ if spec is not None and spec[0] == cls.__module__ else None


def encode_world(obj: Any) -> Any:
    """The snapshot as msgpack-ready values (arrays and numpy scalars stay as they are)."""
    if obj is None or isinstance(obj, bool | int | float | str | np.ndarray | np.generic):
        return obj
    name = _known(obj)
    if name is not None:
        fields = obj.model_dump() if hasattr(obj, "model_dump") else {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
        return {TYPE: name, **{k: encode_world(v) for k, v in fields.items()}}
    if isinstance(obj, dict) or hasattr(obj, "items"):
        return {str(k): encode_world(v) for k, v in obj.items()}
    if isinstance(obj, tuple):
        return {TUPLE: [encode_world(v) for v in obj]}
    if isinstance(obj, frozenset | set):
        return {FROZENSET: [encode_world(v) for v in sorted(obj, key=repr)]}
    if isinstance(obj, list):
        return [encode_world(v) for v in obj]
    raise TypeError(f"cannot send a {type(obj).__name__} as world state")


def decode_world(data: Any) -> Any:
    """Rebuild a snapshot from :func:`encode_world`'s form; raise ``ValueError`` for an unknown type."""
    if isinstance(data, list):
        return [decode_world(v) for v in data]
    if not isinstance(data, dict):
        return data
    if TUPLE in data:
        return tuple(decode_world(v) for v in data[TUPLE])
    if FROZENSET in data:
        return frozenset(decode_world(v) for v in data[FROZENSET])
    if TYPE not in data:
        return {k: decode_world(v) for k, v in data.items()}
    name = data[TYPE]
    if name not in WORLD_TYPES:
        raise ValueError(f"world state names an unknown type {name!r}")
    module, attr = WORLD_TYPES[name]
    cls = getattr(importlib.import_module(module), attr)
    fields = {k: decode_world(v) for k, v in data.items() if k != TYPE}
    try:
        return cls.model_validate(fields) if hasattr(cls, "model_validate") else cls(**fields)
    except (TypeError, ValueError) as e:
        raise ValueError(f"malformed {name} in world state: {e}") from e
