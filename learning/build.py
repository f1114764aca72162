"""``esk dataset build RUN_DIR... out=DIR``: recorded runs (``esk collect``) → a LeRobotDataset v3.0.

A RUN_DIR may be a sweep dir: every ``recordings/`` folder below it is read. Episodes keep their outcome
(``success``, ``recovered``, ``recoveries``, ``seed``, ``task_name`` in the episodes table), failed ones included,
so users filter. A vision run's true object poses become ``privileged.<object>/…`` columns: training targets
(the vision actor's auxiliary loss), outside ``observation.*`` and never part of a sample's request.
``language=true`` adds lerobot's ``language_persistent`` column (rows of style ``subtask`` and ``plan`` with the
time each became active, and on memory tasks ``memory`` rows: what the loop remembered, from when the actor was
first given it; ``memory=false`` leaves those out); lerobot 0.4.x refuses that dtype, so it is off by default.
Videos are
the slow part: a rerun after a kill keeps the ones already encoded. Progress is shown with rich.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import time
import zipfile
from collections.abc import Collection
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from omegaconf import DictConfig, OmegaConf

from engine import ConfigError
from engine.app.cli import CONFIG
from learning import lerobot as lr
from learning.record import array_headers, load_recording
from skills.memory import MEMORY_KINDS

BUILD_CONFIG = {**CONFIG, "config_name": "dataset"}


def find_recordings(runs: list[str]) -> list[Path]:
    """Every ``recordings/episode_*.npz`` under the run (or sweep) dirs, in a stable order."""
    out: list[Path] = []
    for run in runs:
        root = Path(run)
        if not root.is_dir():
            raise ConfigError("runs", f"no such run dir: {run}", hint="pass run dirs written by `esk collect`")
        found = sorted(root.rglob("recordings/episode_*.npz"))
        if not found:
            raise ConfigError(str(root), "recordings: none found (was it written by `esk collect`?)", hint="run `esk collect` first")
        out.extend(found)
    return out


def _unreadable(path: Path, e: Exception) -> ConfigError:
    return ConfigError(
        str(path), f"recording: unreadable ({str(e).splitlines()[0][:100]})", hint="delete it and collect that episode again"
    )


def _load(path: Path, keys: Collection[str] | None = None) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    try:
        return load_recording(path, keys)
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as e:
        raise _unreadable(path, e) from None


def _is_camera(key: str, shape: tuple[int, ...], dtype: np.dtype) -> bool:
    """A recording's camera frames are its ``frame/obs/*`` arrays that are images (N, H, W, 3) uint8."""
    return key.startswith("frame/obs/") and dtype == np.uint8 and len(shape) == 4


def camera_frames(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """A recording's camera frames by dataset key."""
    return {lr.IMAGE_PREFIX + k[len("frame/obs/") :]: v for k, v in arrays.items() if _is_camera(k, v.shape, v.dtype)}


def _headers(path: Path) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    try:
        return array_headers(path)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
        raise _unreadable(path, e) from None


def _cameras(headers: dict[str, tuple[tuple[int, ...], np.dtype]]) -> dict[str, tuple[int, ...]]:
    return {k: shape for k, (shape, dtype) in headers.items() if _is_camera(k, shape, dtype)}


def camera_shapes(path: Path) -> dict[str, tuple[int, ...]]:
    """A recording's cameras by recording key (``frame/obs/front_close``): their frames' shape, from the headers alone."""
    return _cameras(_headers(path))


def episode_from_recording(path: Path, fps: int, language: bool, memory: bool = True) -> lr.Episode:
    """One recording → an :class:`~learning.lerobot.Episode` (frames carry the request their chunk answered), its
    camera frames left unread (``Episode.cameras`` names them, :func:`camera_frames` reads them)."""
    headers = _headers(path)
    cams = _cameras(headers)
    meta, arrays = _load(path, [k for k in headers if k not in cams])
    requests = meta.get("requests")
    if requests is None:
        raise ConfigError(str(path), "meta.requests: missing")
    for key in ("frame/action", "frame/request"):
        if key not in arrays:
            raise ConfigError(str(path), f"{key}: missing")
    which = arrays["frame/request"]
    n = len(which)
    if n and (which.min() < 0 or which.max() >= len(requests)):
        raise ConfigError(str(path), "frame/request: refers to a request the recording lacks")
    columns: dict[str, np.ndarray] = {"action": arrays["frame/action"].astype(np.float32)}
    for key, value in arrays.items():
        if key.startswith("frame/obs/"):
            columns[lr.FEATURE_PREFIX + key[len("frame/obs/") :]] = value.reshape(n, -1).astype(np.float32)
    for key, value in arrays.items():  # true object poses of a vision run: training targets, not request fields
        if key.startswith("frame/privileged/"):
            columns[lr.PRIVILEGED_PREFIX + key[len("frame/privileged/") :]] = value.reshape(n, -1).astype(np.float32)
    req = [requests[i] for i in which]
    segment = np.zeros(n, dtype=np.int64)
    for t in range(1, n):
        same = req[t]["subgoal_index"] == req[t - 1]["subgoal_index"] and req[t]["subgoal"] == req[t - 1]["subgoal"]
        segment[t] = segment[t - 1] + (0 if same else 1)
    first = np.ones(n, dtype=bool)
    first[1:] = which[1:] != which[:-1]
    columns["request.live"] = first  # this frame's observation is the live request's own
    labels = arrays.get("request/label")  # absent in recordings made before DAgger: every chunk was a label
    if labels is not None and len(labels) != len(requests):
        raise ConfigError(str(path), f"request/label: {len(labels)} values for {len(requests)} requests")
    columns["action.label"] = np.ones(n, dtype=bool) if labels is None else labels.astype(bool)[which]
    columns["request.subgoal_index"] = np.array([r["subgoal_index"] for r in req], dtype=np.int64)
    columns["request.chunks_on_subgoal"] = np.array([r["chunks_on_subgoal"] for r in req], dtype=np.int64)
    columns["request.horizon"] = np.array([r["horizon"] for r in req], dtype=np.int64)
    columns["subgoal.segment"] = segment
    tasks = [r["subgoal"] if r["subgoal"] is not None else r["instruction"] for r in req]
    strings = {
        "request.instruction": [r["instruction"] for r in req],
        "request.task": [r["task"] for r in req],
        "request.plan": [json.dumps(r["plan"]) for r in req],
        "request.entities": [json.dumps(r["entities"], sort_keys=True) for r in req],
    }
    rows = None
    if language:
        rows = []
        for t in range(n):
            if t == 0 or req[t]["plan"] != req[t - 1]["plan"]:
                rows.append(
                    {
                        "role": "assistant",
                        "content": "; ".join(req[t]["plan"]),
                        "style": "plan",
                        "timestamp": t / fps,
                        "camera": None,
                        "tool_calls": None,
                    }
                )
            if t == 0 or segment[t] != segment[t - 1]:
                rows.append(
                    {"role": "assistant", "content": tasks[t], "style": "subtask", "timestamp": t / fps, "camera": None, "tool_calls": None}
                )
        if memory:
            rows.extend(memory_rows(columns, meta.get("entity_kinds", {}), fps))
        rows.sort(key=lambda r: r["timestamp"])
    info = {k: v for k, v in meta.items() if k != "requests"}
    info["source"] = str(path)
    cameras = {lr.IMAGE_PREFIX + k[len("frame/obs/") :]: tuple(v[1:]) for k, v in cams.items()}
    return lr.Episode(columns=columns, meta=info, tasks=tasks, strings=strings, language=rows, cameras=cameras)


def memory_rows(columns: dict[str, np.ndarray], kinds: dict[str, str], fps: int) -> list[dict[str, Any]]:
    """``memory`` rows: what the loop remembered for the task's remembered names (kinds ``alias`` and ``place``),
    read from the readings the actor was given; a row whenever that memory first appears or changes."""
    names = sorted(n for n, k in kinds.items() if k in MEMORY_KINDS and lr.FEATURE_PREFIX + f"{n}/center" in columns)
    if not names:
        return []
    centers = {n: columns[lr.FEATURE_PREFIX + f"{n}/center"] for n in names}
    regions = {
        k[len(lr.FEATURE_PREFIX) : -len("/center")]: v
        for k, v in columns.items()
        if k.startswith(lr.FEATURE_PREFIX) and k.endswith("/center") and k[len(lr.FEATURE_PREFIX) : -len("/center")] not in names
    }
    rows, last = [], None
    for t in range(len(next(iter(centers.values())))):
        text = "; ".join(_remembered(n, centers[n][t], kinds[n], {r: c[t] for r, c in regions.items()}) for n in names)
        if text != last:
            rows.append({"role": "assistant", "content": text, "style": "memory", "timestamp": t / fps, "camera": None, "tool_calls": None})
            last = text
    return rows


def _remembered(name: str, center: np.ndarray, kind: str, regions: dict[str, np.ndarray]) -> str:
    """One remembered name as text: an alias names the region it stands for, a place its position."""
    where = "(" + ", ".join(f"{float(v):.3f}" for v in center) + ")"
    if kind == "alias":
        same = [r for r, c in regions.items() if np.allclose(c, center, atol=1e-4)]
        if same:
            return f"{name} is {same[0]} at {where}"
    return f"{name} is at {where}"


def _written(out: Path) -> dict[int, dict[str, Any]]:
    """The episodes table an earlier build of ``out`` wrote, by episode index ({} if none: a first or killed build)."""
    try:
        return {r["episode_index"]: r for r in pq.read_table(out / lr.EPISODES_PATH.format(chunk_index=0, file_index=0)).to_pylist()}
    except (OSError, pa.ArrowException, KeyError):
        return {}


def _camera_stats(row: dict[str, Any], camera: str) -> dict[str, Any] | None:
    """A camera's per-episode statistics as an earlier build wrote them in the episodes table, or None."""
    stats = {k[len(f"stats/{camera}/") :]: v for k, v in row.items() if k.startswith(f"stats/{camera}/") and v is not None}
    return stats if "count" in stats and "mean" in stats else None


def build(
    runs: list[str],
    out: str | Path,
    *,
    fps: int = 25,
    language: bool = False,
    memory: bool = True,
    codec: str = "libx264",
    pix_fmt: str = "yuv420p",
    data_file_mb: int = 100,
    progress: bool | None = None,
    log: Any = print,
) -> dict[str, Any]:
    """Write the dataset; return its info.json."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    t0 = time.perf_counter()
    paths = find_recordings(runs)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    earlier = _written(out)
    for stale in ("meta", "data"):  # rewritten from the recordings every time; videos are kept (resume)
        shutil.rmtree(out / stale, ignore_errors=True)
    episodes: list[lr.Episode] = []
    columns = Progress(
        TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn(), disable=progress is False
    )
    cameras: dict[str, tuple[int, ...]] = {}
    with columns as bar:
        job = bar.add_task("read recordings", total=len(paths))
        for p in paths:
            # the camera frames are read when the episode's videos are written, one episode at a time: a camera
            # dataset's frames do not fit in memory at once (1,200 two-camera episodes at 128x128: 15 GB)
            episodes.append(episode_from_recording(p, fps, language, memory))
            cameras.update(episodes[-1].cameras)
            bar.advance(job)
    dims: dict[str, int] = {}
    for ep in episodes:
        for key, value in ep.columns.items():
            if value.ndim == 2:
                d = dims.setdefault(key, value.shape[1])
                if d != value.shape[1]:
                    raise ConfigError(
                        ep.meta["source"],
                        f"{key}: {value.shape[1]} values per frame, other episodes have {d}",
                        hint="build datasets from runs of the same env and robot",
                    )
    action_spec = episodes[0].meta.get("action_spec") if episodes else None
    for ep in episodes:
        if ep.meta.get("action_spec", {}).get("shape") != (action_spec or {}).get("shape"):
            raise ConfigError(
                ep.meta["source"], "action_spec.shape: differs from the first episode's", hint="one dataset holds one robot's actions"
            )
    # observation.state: proprioception = the features every episode has that belong to no entity the plans name
    entity_keys = {
        lr.FEATURE_PREFIX + k
        for ep in episodes
        for js in set(ep.strings["request.entities"])
        for keys in json.loads(js).values()
        for k in keys
    }
    common = set.intersection(*({k for k in ep.columns if k.startswith(lr.FEATURE_PREFIX)} for ep in episodes)) if episodes else set()
    state_keys = sorted(common - entity_keys)
    for ep in episodes:
        ep.columns["observation.state"] = (
            np.concatenate([ep.columns[k] for k in state_keys], axis=1) if state_keys else np.zeros((ep.length, 0), np.float32)
        )
    dims["observation.state"] = sum(dims[k] for k in state_keys)
    float_keys = [
        "observation.state",
        *sorted(k for k in dims if k.startswith(lr.FEATURE_PREFIX)),
        *sorted(k for k in dims if k.startswith(lr.PRIVILEGED_PREFIX)),
        "action",
    ]
    names = {
        "observation.state": [f"{k[len(lr.FEATURE_PREFIX) :]}[{i}]" for k in state_keys for i in range(dims[k])],
        "action": list((action_spec or {}).get("names") or [f"a{i}" for i in range(dims.get("action", 0))]),
    }
    task_list: list[str] = []
    for ep in episodes:
        for t in ep.tasks:
            if t not in task_list:
                task_list.append(t)
    task_ids = {t: i for i, t in enumerate(task_list)}
    # data files (≤ data_file_mb each) and videos (one file per episode, kept across reruns)
    ep_rows: list[dict[str, Any]] = []
    stats_parts: dict[str, list[dict[str, Any]]] = {k: [] for k in [*float_keys, *cameras]}
    file_index, tables, size, start = 0, [], 0, 0
    with columns as bar:
        job = bar.add_task("write frames" + (" and videos" if cameras else ""), total=len(episodes))
        for i, ep in enumerate(episodes):
            table = lr.frame_table(ep, i, start, task_ids, fps, float_keys, dims, language)
            if tables and size + table.nbytes > data_file_mb * 2**20:
                _write_data(out, file_index, tables)
                file_index, tables, size = file_index + 1, [], 0
            tables.append(table)
            size += table.nbytes
            row: dict[str, Any] = {
                "episode_index": i,
                "tasks": list(dict.fromkeys(ep.tasks)),
                "length": ep.length,
                "data/chunk_index": file_index // lr.CHUNKS_SIZE,
                "data/file_index": file_index % lr.CHUNKS_SIZE,
                "dataset_from_index": start,
                "dataset_to_index": start + ep.length,
                "meta/episodes/chunk_index": 0,
                "meta/episodes/file_index": 0,
            }
            # an episode's video is kept where the same recording wrote it (or, after a killed build, where nothing says
            # otherwise), and its camera frames are read only for a video to write or statistics not kept with it
            before = earlier.get(i, {})
            rels = {
                c: lr.VIDEO_PATH.format(video_key=c, chunk_index=i // lr.CHUNKS_SIZE, file_index=i % lr.CHUNKS_SIZE) for c in ep.cameras
            }
            same = before.get("source", ep.meta["source"]) == ep.meta["source"] and before.get("length", ep.length) == ep.length
            kept = {c for c, rel in rels.items() if same and (out / rel).is_file()}
            cam_stats = {c: _camera_stats(before, c) for c in kept}
            keys = ["frame/obs/" + c[len(lr.IMAGE_PREFIX) :] for c in rels if cam_stats.get(c) is None]
            frames_of = camera_frames(_load(Path(ep.meta["source"]), keys)[1]) if keys else {}
            for cam, rel in rels.items():
                if cam not in kept:
                    lr.write_video(out / rel, frames_of[cam], fps, codec, pix_fmt)
                if cam_stats.get(cam) is None:
                    frames = frames_of[cam]
                    cam_stats[cam] = lr.stats_of(frames[:: max(1, len(frames) // 10)])
                stats_parts[cam].append(cam_stats[cam])
                row.update({f"stats/{cam}/{stat}": value for stat, value in cam_stats[cam].items()})
                row.update(
                    {
                        f"videos/{cam}/chunk_index": i // lr.CHUNKS_SIZE,
                        f"videos/{cam}/file_index": i % lr.CHUNKS_SIZE,
                        f"videos/{cam}/from_timestamp": 0.0,
                        f"videos/{cam}/to_timestamp": ep.length / fps,
                    }
                )
            for key in float_keys:
                if key in ep.columns:
                    s = lr.stats_of(ep.columns[key])
                    stats_parts[key].append(s)
                    for stat, value in s.items():
                        row[f"stats/{key}/{stat}"] = value
            m = ep.meta
            row.update(
                {
                    "task_name": m.get("task", ""),
                    "seed": int(m.get("seed", -1)),
                    "success": bool(m.get("success", False)),
                    "recoveries": int(m.get("recoveries", 0)),
                    "recovered": bool(m.get("success")) and int(m.get("recoveries", 0)) > 0,
                    "teacher": str(m.get("teacher") or ""),  # DAgger: whose chunks are this episode's labels ("": all of them are)
                    "agent_failures": int(m.get("agent_failures", 0)),
                    "infra_failures": int(m.get("infra_failures", 0)),
                    "source": m["source"],
                }
            )
            ep_rows.append(row)
            start += ep.length
            bar.advance(job)
        if tables:
            _write_data(out, file_index, tables)
    stats = {k: lr.merge_stats(v) for k, v in stats_parts.items() if v}
    (out / "meta").mkdir(parents=True, exist_ok=True)
    _write_json(out / "meta" / "stats.json", stats)
    lr.write_tasks(out / "meta" / "tasks.parquet", task_list)
    ep_table = pa.Table.from_pylist(ep_rows)
    ep_path = out / lr.EPISODES_PATH.format(chunk_index=0, file_index=0)
    ep_path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(ep_table, ep_path)
    info = {
        "codebase_version": lr.CODEBASE_VERSION,
        "robot_type": "jaco",
        "fps": fps,
        "total_episodes": len(episodes),
        "total_frames": start,
        "total_tasks": len(task_list),
        "chunks_size": lr.CHUNKS_SIZE,
        "data_files_size_in_mb": data_file_mb,
        "video_files_size_in_mb": 500,
        "splits": {"train": f"0:{len(episodes)}"},
        "data_path": lr.DATA_PATH,
        "video_path": lr.VIDEO_PATH if cameras else None,
        "features": lr.feature_info(float_keys, dims, names, cameras, fps, codec, language, pix_fmt),
        "embodiedskills": {
            "state_keys": [k[len(lr.FEATURE_PREFIX) :] for k in state_keys],
            "action_spec": action_spec,
            "language": language,
            # names no sensor reports, which the loop (or a vision actor) remembers: a cue's zone, an object's start
            "memory": sorted({n for ep in episodes for n, k in ep.meta.get("entity_kinds", {}).items() if k in MEMORY_KINDS}),
            "built_s": round(time.perf_counter() - t0, 2),
            "runs": [str(r) for r in runs],
        },
    }
    _write_json(out / "meta" / "info.json", info)  # last: a dataset without info.json is incomplete
    log(
        f"wrote {len(episodes)} episodes, {start} frames, {len(task_list)} tasks → {out} ({_du(out) / 2**20:.1f} MiB, {time.perf_counter() - t0:.1f}s)"
    )
    return info


def _write_data(out: Path, file_index: int, tables: list[pa.Table]) -> None:
    path = out / lr.DATA_PATH.format(chunk_index=file_index // lr.CHUNKS_SIZE, file_index=file_index % lr.CHUNKS_SIZE)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(pa.concat_tables(tables, promote_options="default"), tmp)
    os.replace(tmp, path)


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, path)


def _du(root: Path) -> int:
    return sum(p.stat().st_size for p in root.rglob("*") if p.is_file())


@hydra.main(**BUILD_CONFIG)
def build_app(cfg: DictConfig) -> None:
    """``esk dataset build``."""
    c = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(c, dict)
    if not c.get("runs"):
        raise ConfigError("runs", "no run dirs given", hint="esk dataset build RUN_DIR... out=DIR")
    if not c.get("out"):
        raise ConfigError("out", "no output dir given", hint="esk dataset build RUN_DIR... out=DIR")
    build(
        [str(r) for r in c["runs"]],
        c["out"],
        fps=int(c["fps"]),
        language=bool(c["language"]),
        memory=bool(c.get("memory", True)),
        codec=str(c["codec"]),
        pix_fmt=str(c.get("pix_fmt") or "yuv420p"),
        data_file_mb=int(c["data_file_mb"]),
        progress=c.get("progress"),
    )


def run_dir_argv(prog: str, flags: list[str], words: list[str]) -> list[str]:
    """Hydra's argv for a verb that takes run dirs: positional words become ``runs=[...]``; nothing is
    written into the working dir (no run dir, no ``.hydra``, no job log)."""
    runs = [w for w in words if "=" not in w]
    overrides = [w for w in words if "=" in w]
    if runs:
        overrides.append("runs=[" + ",".join(json.dumps(r) for r in runs) + "]")
    quiet = ["hydra.run.dir=.", "hydra.output_subdir=null", "hydra/job_logging=none", "hydra/hydra_logging=none"]
    return [prog, *flags, *quiet, *overrides]


def main() -> None:
    """``esk dataset build RUN_DIR... key=value...``: positional run dirs become ``runs=[...]``."""
    from engine.app.hydra_errors import EXIT_CONFIG, die

    prog, *args = sys.argv
    flags = [a for a in args if a.startswith("-")]
    words = [a for a in args if not a.startswith("-")]
    if words and words[0] == "export":  # the agentic layer's chat export (learning/agentic/chat.py)
        from learning.agentic.chat import main as export_main

        return export_main(words[1:], flags)
    if not words or words[0] != "build":
        if "--help" in flags or "-h" in flags:
            sys.stdout.write(
                "usage: esk dataset build RUN_DIR... out=DIR [language=true [memory=false]] [fps=25] [codec=libx264] [pix_fmt=yuv420p]\n"
            )
            sys.exit(0)
        die(EXIT_CONFIG, "esk: config error: dataset: expected a subcommand; usage: esk dataset build RUN_DIR... out=DIR")
    sys.argv = run_dir_argv(prog, flags, words[1:])
    build_app()
