"""Physics states at every chunk boundary, beside the trace: ``<trace>.states`` holds raw float64 rows
(one MuJoCo integration state each, ~1–2 KB), ``<trace>.states.index`` one line per row (loop step, env
step, latched predicates). Both are appended and flushed as the episode runs, like the trace itself.

:class:`StateRecorder` is an observer the runner adds next to the trace writer (rows at the episode start
and after every executed chunk); :func:`read_states` reads them back for ``esk replay`` and ``fork=``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import IO, Any

import numpy as np

from envs.state import EnvState


def states_paths(trace_path: str | Path) -> tuple[Path, Path]:
    """The binary rows and their index next to a trace file."""
    trace_path = Path(trace_path)
    return trace_path.with_name(trace_path.stem + ".states"), trace_path.with_name(trace_path.stem + ".states.index")


class StateRecorder:
    """Observer writing the env's state at the episode start and after every executed chunk."""

    def __init__(self, env: Any, trace_path: str | Path) -> None:
        self.env = env
        self.rows_path, self.index_path = states_paths(trace_path)
        self._rows: IO[bytes] | None = None
        self._index: IO[str] | None = None
        self._count = 0

    def on_event(self, event: Any) -> None:
        """Record on ``header`` (after reset) and ``chunk`` events; close on ``end``."""
        kind = event.type
        if kind == "header":
            self._open()
            self._write(event.step)
        elif kind == "chunk" and self._rows is not None:
            self._write(event.step)
        elif kind == "end":
            self.close()

    def _open(self) -> None:
        self.close()
        self.rows_path.parent.mkdir(parents=True, exist_ok=True)
        self._rows, self._index, self._count = self.rows_path.open("wb"), self.index_path.open("w", encoding="utf-8"), 0

    def _write(self, step: int) -> None:
        state = self.env.state()
        assert self._rows is not None and self._index is not None
        self._rows.write(np.ascontiguousarray(state.physics, dtype="<f8").tobytes())
        self._rows.flush()
        line = {
            "row": self._count,
            "step": int(step),
            "env_steps": int(state.steps),
            "size": int(state.physics.size),
            "latched": state.latched,
        }
        self._index.write(json.dumps(line) + "\n")
        self._index.flush()
        self._count += 1

    def close(self) -> None:
        """Close both files (a later header opens them anew)."""
        for f in (self._rows, self._index):
            if f is not None:
                f.close()
        self._rows = self._index = None


def read_states(trace_path: str | Path) -> list[tuple[dict[str, Any], EnvState]]:
    """Every saved ``(index line, EnvState)`` of a trace, in order (a torn last row is dropped)."""
    rows_path, index_path = states_paths(trace_path)
    if not rows_path.is_file() or not index_path.is_file():
        raise FileNotFoundError(
            f"{trace_path}: no saved physics states beside it ({rows_path.name}); record the run with this version of esk"
        )
    data = np.fromfile(rows_path, dtype="<f8")
    out = []
    offset = 0
    for line in index_path.read_text(encoding="utf-8").splitlines():
        try:
            meta = json.loads(line)
        except json.JSONDecodeError:
            break
        size = int(meta["size"])
        if offset + size > data.size:
            break
        out.append((meta, EnvState(data[offset : offset + size].copy(), int(meta["env_steps"]), meta.get("latched", []))))
        offset += size
    return out
