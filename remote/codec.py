"""Frames of the OpenPI protocol: msgpack with numpy arrays as maps with byte keys, never pickle.

An array travels as ``{b"__ndarray__": True, b"data": raw bytes, b"dtype": "<f4", b"shape": [H, D]}`` and a
numpy scalar as ``{b"__npgeneric__": True, b"data": item, b"dtype": …}`` — the layout the upstream
``openpi-client`` reads and writes. Only plain numeric dtypes are accepted on the way in (an object dtype
would turn received bytes into pointers), and the byte count must match the declared shape.
"""

from __future__ import annotations

from typing import Any

import msgpack
import numpy as np

#: dtype kinds that may cross the wire: bool, signed/unsigned ints, floats.
_KINDS = frozenset("biuf")


class FrameError(ValueError):
    """A frame that is not a valid msgpack-numpy message."""


def _default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind not in _KINDS:
            raise FrameError(f"cannot send arrays of dtype {obj.dtype}")
        data = np.ascontiguousarray(obj)
        return {b"__ndarray__": True, b"data": data.tobytes(), b"dtype": data.dtype.str, b"shape": list(data.shape)}
    if isinstance(obj, np.generic):
        if obj.dtype.kind not in _KINDS:
            raise FrameError(f"cannot send scalars of dtype {obj.dtype}")
        return {b"__npgeneric__": True, b"data": obj.item(), b"dtype": obj.dtype.str}
    raise FrameError(f"cannot send a {type(obj).__name__}")


def _dtype(value: Any) -> np.dtype:
    try:
        dtype = np.dtype(value.decode() if isinstance(value, bytes) else str(value))
    except TypeError as e:
        raise FrameError(f"bad dtype {value!r}") from e
    if dtype.kind not in _KINDS or dtype.hasobject:
        raise FrameError(f"refused dtype {dtype}")
    return dtype


def _hook(obj: dict[Any, Any]) -> Any:
    if b"__ndarray__" in obj:
        dtype = _dtype(obj.get(b"dtype"))
        shape, data = obj.get(b"shape"), obj.get(b"data")
        if not isinstance(data, bytes) or not isinstance(shape, list | tuple) or not all(isinstance(n, int) and n >= 0 for n in shape):
            raise FrameError("malformed array")
        if int(np.prod(shape, dtype=np.int64)) * dtype.itemsize != len(data):
            raise FrameError(f"array of shape {list(shape)} {dtype} does not hold {len(data)} bytes")
        return np.frombuffer(data, dtype=dtype).reshape(shape).copy()
    if b"__npgeneric__" in obj:
        return _dtype(obj.get(b"dtype")).type(obj.get(b"data"))
    return obj


def _no_ext(code: int, data: bytes) -> Any:
    raise FrameError(f"msgpack extension type {code} is not accepted")


def packb(obj: Any) -> bytes:
    """Encode a message (dicts, lists, strings, numbers, numpy arrays and scalars)."""
    return msgpack.packb(obj, default=_default, use_bin_type=True)


def unpackb(data: bytes) -> Any:
    """Decode a message; raise :class:`FrameError` for anything malformed (nothing is ever unpickled)."""
    if not isinstance(data, bytes | bytearray | memoryview):
        raise FrameError(f"expected a binary frame, got {type(data).__name__}")
    try:
        return msgpack.unpackb(data, object_hook=_hook, ext_hook=_no_ext, raw=False)
    except FrameError:
        raise
    except Exception as e:
        raise FrameError(f"not a msgpack frame ({type(e).__name__}: {e})") from e
