"""Episode traces: one JSONL file per episode, appended as it happens and flushed decision by decision.

The first line is the header (schema version, task, seed). Arrays larger than ``inline_max`` elements go
to an append-only binary sidecar ``<trace>.arrays`` and are referenced from the line by offset, dtype and
shape (writing raw bytes is ~20x cheaper than printing floats as JSON, and exact). A killed process leaves
a readable prefix of both: :func:`read_trace` skips a torn last line and says so.
"""

from __future__ import annotations

import dataclasses
import json
import logging
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np
import orjson

from engine.errors import EskError
from engine.record.values import SUMMARY_STR, decode, encode
from engine.runtime.events import (
    SCHEMA_VERSION,
    ArtifactWritten,
    DecisionBlocked,
    DecisionMade,
    EpisodeEnd,
    EpisodeStart,
    Event,
    event_from_dict,
)

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())


#: What a redacted secret reads as in traces and summaries.
REDACTED = "<redacted>"

_OPTIONS = orjson.OPT_NON_STR_KEYS | orjson.OPT_APPEND_NEWLINE | orjson.OPT_PASSTHROUGH_DATACLASS
#: Events that start a decision: the events before them are a finished decision and go to disk.
_BOUNDARY = frozenset((DecisionMade, DecisionBlocked, EpisodeStart, EpisodeEnd))


class TraceWriter:
    """An observer writing every event of one episode to ``path``, flushed decision by decision.

    The events of a decision are buffered and written (arrays first, then the lines) when the next decision
    starts, when the episode ends, and on close: a SIGKILL loses at most the decision being made, and what is
    on disk is always a readable prefix. The header is on disk as soon as the episode starts.
    ``redact``: strings (secrets from ``${oc.env:…}``) replaced by ``<redacted>`` wherever they appear.
    """

    def __init__(self, path: str | Path, *, values: bool = True, inline_max: int = 4, redact: Iterable[str] = ()) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.arrays_path = arrays_path(self.path)
        self.values = values
        self.inline_max = inline_max
        self._redact = [(orjson.dumps(s)[1:-1], orjson.dumps(REDACTED)[1:-1]) for s in redact if s]
        self._arrays: IO[bytes] | None = None
        self._pending: list[bytes] = []  # array bytes not yet on disk
        self._lines: list[bytes] = []  # lines not yet on disk
        self._offset = 0
        self._file: IO[bytes] | None = None
        self._closed = False

    def on_event(self, event: Event) -> None:
        """Buffer one event; at a decision boundary, write what the previous decision produced."""
        if self._closed:
            return
        cls = type(event)
        if cls in _BOUNDARY and self._lines:
            self.flush()
        data = event.to_dict()  # a dict, not the dataclass: orjson writes a dict about twice as fast
        if cls is ArtifactWritten and not self.values:
            data["value"] = None
        try:  # values: dataclasses tagged with their type, arrays to the sidecar (``_default``)
            line = orjson.dumps(data, default=self._default, option=_OPTIONS)
        except TypeError:  # a key orjson cannot write (a tuple), a lone surrogate: the slow, general path
            line = self._slow_line(event)
        if self._redact:
            for secret, mask in self._redact:
                line = line.replace(secret, mask)
        self._lines.append(line)
        if cls is EpisodeStart or cls is EpisodeEnd:
            self.flush()

    def flush(self) -> None:
        """Write the buffered arrays, then the lines that reference them, and flush both."""
        if self._pending:  # the arrays reach the disk before the lines that reference them
            if self._arrays is None:
                self._arrays = open(self.arrays_path, "wb", buffering=0)  # noqa: SIM115 - closed in close()
            _write_all(self._arrays, b"".join(self._pending))
            self._pending.clear()
        if self._lines:
            if self._file is None:
                self._file = open(self.path, "wb", buffering=0)  # noqa: SIM115 - closed in close()
            _write_all(self._file, b"".join(self._lines))
            self._lines.clear()

    def _default(self, obj: Any) -> Any:
        """What orjson cannot write itself: value dataclasses, arrays, numpy scalars, events, other mappings."""
        cls = type(obj)
        names = _DATACLASS_FIELDS.get(cls)
        if names is not None:  # the common case: a value type (tagged, so the trace reads back typed)
            out: dict[str, Any] = {"__type__": cls.__name__}
            for name in names:
                out[name] = getattr(obj, name)
            return out
        if cls is np.ndarray or isinstance(obj, np.ndarray):
            if obj.size <= self.inline_max:
                return {"__array__": obj.tolist(), "dtype": obj.dtype.str, "shape": list(obj.shape)}
            return self._store_array(obj)
        if isinstance(obj, np.generic):
            return obj.item()
        if isinstance(obj, Event):
            data = obj.to_dict()
            if cls is ArtifactWritten and not self.values:
                data["value"] = None
            return data
        if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
            _DATACLASS_FIELDS[cls] = tuple(f.name for f in dataclasses.fields(obj))
            return self._default(obj)
        if isinstance(obj, Mapping):
            return {str(k): v for k, v in obj.items()}
        if isinstance(obj, set | frozenset):
            return list(obj)
        return {"__repr__": repr(obj)[:SUMMARY_STR]}

    def _slow_line(self, event: Event) -> bytes:
        data = event.to_dict()
        if isinstance(event, ArtifactWritten):
            data["value"] = encode(event.value, self._store_array, self.inline_max) if self.values else None
        return (_ENCODER.encode(data) + "\n").encode("utf-8", "backslashreplace")

    def _store_array(self, array: np.ndarray) -> dict[str, Any]:
        data = np.ascontiguousarray(array)
        ref = {"__array_ref__": self.arrays_path.name, "offset": self._offset, "dtype": data.dtype.str, "shape": list(data.shape)}
        self._pending.append(data.tobytes())
        self._offset += data.nbytes
        return ref

    def close(self) -> None:
        """Write what is buffered and close the files (further events are ignored)."""
        if self._closed:
            return
        self.flush()
        self._closed = True
        if self._file is not None:
            self._file.close()
            self._file = None
        if self._arrays is not None:
            self._arrays.close()
            self._arrays = None


_DATACLASS_FIELDS: dict[type, tuple[str, ...]] = {}
_ENCODER = json.JSONEncoder(separators=(",", ":"), check_circular=False, default=lambda o: _fallback(o))


def _write_all(f: IO[bytes], data: bytes) -> None:
    """One unbuffered write per decision (one system call, nothing left in a user-space buffer)."""
    view = memoryview(data)
    while view:
        written = f.write(view)
        if not written:
            raise OSError(f"could not write the trace ({f.name})")
        view = view[written:]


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


class TraceError(EskError):
    """A file that is not a readable trace (bad input: the CLI exits 2 naming the file)."""


def _loads(line: bytes) -> Any:
    try:
        return orjson.loads(line)
    except orjson.JSONDecodeError:
        return json.loads(line)  # traces of older versions may hold NaN, which orjson does not read


def read_trace(path: str | Path) -> Trace:
    """Load a trace into typed events. Raises :class:`TraceError` naming the file for anything unreadable."""
    path = Path(path)
    try:
        data = path.read_bytes()
        data.decode("utf-8")
    except OSError as e:
        raise TraceError(f"{path}: cannot read the trace ({e.strerror})") from e
    except UnicodeDecodeError as e:
        raise TraceError(f"{path}: not a trace (not UTF-8 text at byte {e.start})") from None
    lines = data.split(b"\n")
    tail = lines.pop()  # b"" when the file ends with a newline
    records: list[Any] = []
    for i, line in enumerate(lines):
        try:
            records.append(_loads(line))
        except ValueError as e:
            raise TraceError(f"{path}:{i + 1}: not a JSON line ({getattr(e, 'msg', e)})") from None
    truncated = False
    if tail:
        try:
            records.append(_loads(tail))
        except ValueError:
            truncated = True  # the process died mid-write: keep the readable prefix
    if not records or not isinstance(records[0], dict) or records[0].get("type") != "header":
        raise TraceError(f"{path}: no trace header on the first line")
    try:
        header = event_from_dict(records[0])
        if header.schema > SCHEMA_VERSION:  # type: ignore[attr-defined]
            raise TraceError(f"{path}: trace schema {header.schema} is newer than this reader ({SCHEMA_VERSION}); upgrade embodiedskills")  # type: ignore[attr-defined]
        events = [event_from_dict(r) for r in records[1:]]
    except (TypeError, ValueError, AttributeError) as e:
        raise TraceError(f"{path}: not a trace of this schema ({e})") from None
    return Trace(path, header, events, truncated)  # type: ignore[arg-type]
