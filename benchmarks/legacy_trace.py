"""The trace writer as it was before the orjson writer (main at 96a814d), kept only to measure against.

It JSON-encodes each event with the standard library after walking artifact values in Python, and flushes
after every event. ``benchmarks/engine_overhead.py`` runs it side by side with ``engine.record.trace``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import IO, Any

import numpy as np

from engine.record.trace import arrays_path
from engine.record.values import encode
from engine.runtime.events import ArtifactWritten, Event


class LegacyTraceWriter:
    """An observer writing every event of one episode to ``path`` as it happens (flush per event)."""

    def __init__(self, path: str | Path, *, values: bool = True, inline_max: int = 4) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.arrays_path = arrays_path(self.path)
        self.values = values
        self.inline_max = inline_max
        self._arrays: IO[bytes] | None = None
        self._pending: list[bytes] = []
        self._offset = 0
        self._file: IO[str] | None = None
        self._closed = False

    def on_event(self, event: Event) -> None:
        if self._closed:
            return
        if self._file is None:
            self._file = self.path.open("w", encoding="utf-8")
        data = event.to_dict()
        if isinstance(event, ArtifactWritten):
            data["value"] = encode(event.value, self._store_array, self.inline_max) if self.values else None
            if self._pending:
                assert self._arrays is not None
                self._arrays.write(b"".join(self._pending))
                self._arrays.flush()
                self._pending.clear()
        self._file.write(_ENCODER.encode(data) + "\n")
        self._file.flush()

    def _store_array(self, array: np.ndarray) -> dict[str, Any]:
        if self._arrays is None:
            self._arrays = self.arrays_path.open("wb")
        data = np.ascontiguousarray(array)
        ref = {"__array_ref__": self.arrays_path.name, "offset": self._offset, "dtype": data.dtype.str, "shape": list(data.shape)}
        self._pending.append(data.tobytes())
        self._offset += data.nbytes
        return ref

    def close(self) -> None:
        self._closed = True
        if self._file is not None:
            self._file.close()
            self._file = None
        if self._arrays is not None:
            self._arrays.close()
            self._arrays = None


def _fallback(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return repr(obj)


_ENCODER = json.JSONEncoder(separators=(",", ":"), check_circular=False, default=_fallback)
