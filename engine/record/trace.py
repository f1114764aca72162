"""Episode traces: one JSONL file per episode, appended and flushed event by event.

The first line is the header (schema version, task, seed). Arrays larger than ``inline_max`` elements go
to an append-only binary sidecar ``<trace>.arrays`` and are referenced from the line by offset, dtype and
shape (writing raw bytes is ~20x cheaper than printing floats as JSON, and exact). A killed process leaves
a readable prefix of both: :func:`read_trace` skips a torn last line and says so.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from engine.errors import EskError
from engine.record.values import decode, encode
from engine.runtime.events import SCHEMA_VERSION, ArtifactWritten, EpisodeStart, Event, event_from_dict

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


class TraceWriter:
    """An observer writing every event of one episode to ``path`` as it happens."""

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
        """Append one event and flush it to disk (the file appears with the first event, the header)."""
        if self._closed:
            return
        if self._file is None:
            self._file = self.path.open("w", encoding="utf-8")
        data = event.to_dict()
        if isinstance(event, ArtifactWritten):
            data["value"] = encode(event.value, self._store_array, self.inline_max) if self.values else None
            if self._pending:  # the arrays reach the disk before the line that references them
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
        """Close the file (further events are ignored)."""
        self._closed = True
        if self._file is not None:
            self._file.close()
            self._file = None
        if self._arrays is not None:
            self._arrays.close()
            self._arrays = None


_ENCODER = json.JSONEncoder(separators=(",", ":"), check_circular=False, default=lambda o: _fallback(o))


def arrays_path(trace_path: Path) -> Path:
    """The binary sidecar next to a trace file."""
    return trace_path.with_name(trace_path.stem + ".arrays")


def _fallback(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return repr(obj)


@dataclass
class Trace:
    """A trace read back: the header, the typed events, and whether the file ended mid-line."""

    path: Path
    header: EpisodeStart
    events: list[Event] = field(default_factory=list)
    truncated: bool = False
    _sidecar: np.ndarray | None = field(default=None, repr=False)

    def of_type(self, cls: type[Event]) -> list[Any]:
        """Events of one type, in order."""
        return [e for e in self.events if isinstance(e, cls)]

    def value(self, event: ArtifactWritten) -> Any:
        """Decode an artifact event's value, loading referenced arrays from the sidecar."""
        return decode(event.value, self._load)

    def _load(self, ref: dict[str, Any]) -> np.ndarray:
        if self._sidecar is None:
            self._sidecar = np.fromfile(self.path.parent / ref["__array_ref__"], dtype=np.uint8)
        dtype = np.dtype(ref["dtype"])
        count = int(np.prod(ref["shape"])) if ref["shape"] else 1
        start = int(ref["offset"])
        return self._sidecar[start : start + count * dtype.itemsize].view(dtype).reshape(ref["shape"]).copy()

    @property
    def end(self) -> Any:
        """The episode's end event, or None if the episode did not finish (crash, kill)."""
        from engine.runtime.events import EpisodeEnd

        ends = self.of_type(EpisodeEnd)
        return ends[-1] if ends else None


def read_trace(path: str | Path) -> Trace:
    """Load a trace into typed events. Raises :class:`EskError` for a missing header or a newer schema."""
    path = Path(path)
    lines = path.read_text(encoding="utf-8").split("\n")
    tail = lines.pop()  # "" when the file ends with a newline
    records: list[dict[str, Any]] = []
    for i, line in enumerate(lines):
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError as e:
            raise EskError(f"{path}:{i + 1}: not a JSON line ({e.msg})") from e
    truncated = False
    if tail:
        try:
            records.append(json.loads(tail))
        except json.JSONDecodeError:
            truncated = True  # the process died mid-write: keep the readable prefix
    if not records or records[0].get("type") != "header":
        raise EskError(f"{path}: no trace header on the first line")
    header = event_from_dict(records[0])
    if header.schema > SCHEMA_VERSION:  # type: ignore[attr-defined]
        raise EskError(f"{path}: trace schema {header.schema} is newer than this reader ({SCHEMA_VERSION}); upgrade embodiedskills")  # type: ignore[attr-defined]
    return Trace(path, header, [event_from_dict(r) for r in records[1:]], truncated)  # type: ignore[arg-type]
