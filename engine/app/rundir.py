"""A run dir belongs to one config and one writer, and never loses a finished episode.

- ``episodes.jsonl``: one summary row per finished episode, appended and flushed as it finishes (a kill
  loses at most the episode that was running; a torn last line is skipped). Its first line names the
  config hash. This is what a resume reads.
- ``summary.json``: header, aggregates and every row; written atomically at the start, then at most about
  once a second (and never more than ~2% of the run's time), and at the end — so its cost per episode stays
  flat however long the run is.
- ``.esk.lock``: an exclusive ``flock`` held while a process writes the dir; a second writer is refused
  (the kernel drops the lock when the holder dies, however it dies).

A different config (another :func:`config_hash`) in a dir that holds episodes is refused, and so is
``run.resume=false`` there: choose a new ``hydra.run.dir``.

A sweep point's dir is named by its overrides (``hydra.sweep.subdir: ${esk_dirname:${hydra.job.override_dirname}}``),
so that a rerun of the sweep finds it; :func:`sweep_dirname` keeps that name one valid path component.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import IO, Any

from engine.errors import ConfigError

#: Longest sweep dir name kept whole (a file system allows 255 bytes a path component).
MAX_DIRNAME = 160

SUMMARY = "summary.json"
ROWS = "episodes.jsonl"
LOCK = ".esk.lock"


def sweep_dirname(overrides: str) -> str:
    """A sweep point's dir name from its overrides: one path component (``/`` in a value, a checkpoint path, becomes
    ``%2F``), and a name over :data:`MAX_DIRNAME` bytes keeps its start plus a hash of the whole. Stable: a rerun of
    the sweep finds the same dirs."""
    name = overrides.replace("%", "%25").replace(os.sep, "%2F") or "default"
    if len(name.encode()) <= MAX_DIRNAME:
        return name
    digest = hashlib.sha256(name.encode()).hexdigest()[:16]
    return name.encode()[: MAX_DIRNAME - 17].decode(errors="ignore") + "-" + digest


def register_resolver() -> None:
    """``esk_dirname`` for the config (idempotent)."""
    from omegaconf import OmegaConf

    if not OmegaConf.has_resolver("esk_dirname"):
        OmegaConf.register_new_resolver("esk_dirname", sweep_dirname)


register_resolver()  # at import: a launcher's worker resolves hydra.sweep.subdir after importing the task function


def config_hash(resolved: dict[str, Any]) -> str:
    """Hash of what determines the episodes' outcomes (not how many, nor how they are displayed)."""
    relevant = {k: v for k, v in resolved.items() if k not in ("run", "graph", "report", "hydra")}
    relevant["trace"] = resolved.get("run", {}).get("trace")
    return hashlib.sha256(json.dumps(relevant, sort_keys=True, default=str).encode()).hexdigest()[:16]


def load_summary(out_dir: Path) -> dict[str, Any] | None:
    """The summary.json of a run dir, or None if absent or unreadable."""
    try:
        data = json.loads((out_dir / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Write ``data`` atomically: a reader never sees half a file."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1, default=str) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def previous_episodes(out_dir: Path) -> tuple[str | None, dict[int, dict[str, Any]]]:
    """(config hash, finished rows by episode) of what a run dir already holds (rows file, then summary.json)."""
    chash: str | None = None
    rows: dict[int, dict[str, Any]] = {}
    summary = load_summary(out_dir)
    if summary is not None:
        chash = summary.get("config_hash")
        for row in summary.get("episodes") or []:
            if isinstance(row, dict) and isinstance(row.get("episode"), int):
                rows[row["episode"]] = row
    try:
        lines = (out_dir / ROWS).read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError):
        lines = []
    for line in lines:
        try:
            row = json.loads(line)
        except ValueError:
            continue  # the torn last line of a killed run
        if not isinstance(row, dict):
            continue
        if "config_hash" in row and "episode" not in row:
            chash = row["config_hash"]
        elif isinstance(row.get("episode"), int):
            rows[row["episode"]] = row
    return chash, rows


class RunDir:
    """The one writer of a run dir: lock, resume, appended rows, throttled summary.json."""

    def __init__(self, path: Path, chash: str) -> None:
        self.path = path
        self.chash = chash
        self._lock: IO[str] | None = None
        self._rows: IO[str] | None = None
        self._last_write = 0.0
        self._write_cost = 0.0

    def acquire(self, *, resume: bool) -> dict[int, dict[str, Any]]:
        """Lock the dir and return the episodes it already holds for this config (refusing any other)."""
        self.path.mkdir(parents=True, exist_ok=True)
        lock = (self.path / LOCK).open("a+", encoding="utf-8")
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            lock.seek(0)
            holder = lock.read().strip() or "?"
            lock.close()
            raise ConfigError(
                "hydra.run.dir",
                f"{self.path} is being written by another esk process (pid {holder})",
                hint="wait for it to finish, or choose another hydra.run.dir",
            ) from None
        lock.seek(0)
        lock.truncate()
        lock.write(str(os.getpid()))
        lock.flush()
        self._lock = lock
        try:
            return self._previous(resume)
        except BaseException:
            self.release()
            raise

    def _previous(self, resume: bool) -> dict[int, dict[str, Any]]:
        chash, rows = previous_episodes(self.path)
        if rows and chash is not None and chash != self.chash:
            raise ConfigError(
                "hydra.run.dir",
                f"{self.path} holds {len(rows)} episode(s) of another config (config hash {chash}; this one is {self.chash})",
                hint="choose a new hydra.run.dir, or rerun with that run's config (its config.yaml) to resume it",
            )
        if rows and not resume:
            raise ConfigError(
                "run.resume",
                f"run.resume=false, but {self.path} already holds {len(rows)} finished episode(s)",
                hint="choose a new hydra.run.dir (nothing is overwritten)",
            )
        return rows

    def start(self) -> None:
        """Open the rows file for appending (its first line names the config)."""
        new = not (self.path / ROWS).exists()
        self._rows = (self.path / ROWS).open("a", encoding="utf-8")
        if new:
            self._rows.write(json.dumps({"config_hash": self.chash}) + "\n")
            self._rows.flush()

    def append(self, row: dict[str, Any]) -> None:
        """Record a finished episode (flushed: it survives a kill of this process)."""
        assert self._rows is not None, "start() first"
        self._rows.write(json.dumps(row, default=str) + "\n")
        self._rows.flush()

    def write_summary(self, summary: Callable[[], dict[str, Any]], *, force: bool = False) -> None:
        """summary.json (built by ``summary()`` only when written), unless it was written less than ~1 s ago
        or 50x its own cost ago: see the module doc."""
        now = time.perf_counter()
        if not force and now - self._last_write < max(1.0, 50 * self._write_cost):
            return
        write_json(self.path / SUMMARY, summary())
        self._last_write = time.perf_counter()
        self._write_cost = self._last_write - now

    def release(self) -> None:
        """Close the rows file and drop the lock."""
        if self._rows is not None:
            self._rows.close()
            self._rows = None
        if self._lock is not None:
            self._lock.close()  # closing the descriptor releases the flock
            self._lock = None
