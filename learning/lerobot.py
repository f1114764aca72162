"""The LeRobotDataset v3.0 on-disk layout, written and read with pyarrow and av (no lerobot dependency).

::

    meta/info.json                 codebase_version "v3.0", fps, totals, path templates, features
    meta/stats.json                per feature: min, max, mean, std, count, q01, q10, q50, q90, q99
    meta/tasks.parquet             one row per task string (the index), column task_index
    meta/episodes/chunk-000/file-000.parquet   one row per episode (lengths, offsets, tasks, stats, flags)
    data/chunk-000/file-000.parquet            one row per frame
    videos/observation.images.<cam>/chunk-000/file-NNN.mp4   one file per episode

Each frame's task is the *active subgoal's text*, so a subgoal-conditioned policy trains on it directly.
Besides lerobot's columns a frame carries the request its chunk answered (``request.*``: instruction,
task, plan, subgoal index, chunks spent, horizon, entity keys, whether this frame *is* the live request) and
every raw observation key (``observation.features.<key>``), so a sample is the deployed request field by field.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from engine import ConfigError

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
FEATURE_PREFIX = "observation.features."
IMAGE_PREFIX = "observation.images."
#: True object poses recorded beside a vision run's frames: training targets only, never a model input.
PRIVILEGED_PREFIX = "privileged."
LANGUAGE_PERSISTENT = "language_persistent"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
#: Frame columns with fixed meaning (besides observation.* and action).
INDEX_COLUMNS = ("timestamp", "frame_index", "episode_index", "index", "task_index")
REQUEST_INT = ("request.subgoal_index", "request.chunks_on_subgoal", "request.horizon", "subgoal.segment")
REQUEST_STR = ("request.instruction", "request.task", "request.plan", "request.entities")


def persistent_row_type() -> pa.StructType:
    """lerobot's ``language_persistent`` row: a state active from ``timestamp`` until superseded."""
    return pa.struct(
        [
            pa.field("role", pa.string(), nullable=False),
            pa.field("content", pa.string()),
            pa.field("style", pa.string()),
            pa.field("timestamp", pa.float32(), nullable=False),
            pa.field("camera", pa.string()),
            pa.field("tool_calls", pa.list_(pa.string())),
        ]
    )


@dataclass
class Episode:
    """One episode's frames, ready to write: columns by name (numpy) and metadata (its camera frames are written
    to videos straight from its recording, one episode at a time)."""

    columns: dict[str, np.ndarray]
    meta: dict[str, Any]
    tasks: list[str]  # per frame: the subgoal text (the frame's task)
    strings: dict[str, list[str]]  # per-frame string columns (request.*)
    cameras: dict[str, tuple[int, ...]]  # dataset key -> one frame's shape (H, W, 3)
    language: list[dict[str, Any]] | None = None

    @property
    def length(self) -> int:
        """Number of frames."""
        return len(self.tasks)


def stats_of(values: np.ndarray) -> dict[str, Any]:
    """lerobot's per-feature statistics over axis 0 (per dimension); images give per-channel values in [0, 1]."""
    x = np.asarray(values)
    if x.ndim == 4:  # frames (N, H, W, C) uint8 -> per channel, shape (C, 1, 1) as lerobot writes
        x = x.reshape(-1, x.shape[-1]).astype(np.float64) / 255.0
        out = _stats(x)
        return {k: (np.asarray(v).reshape(-1, 1, 1).tolist() if k != "count" else v) for k, v in out.items()}
    return _stats(x.reshape(len(x), -1).astype(np.float64))


def _stats(x: np.ndarray) -> dict[str, Any]:
    x = x[~np.isnan(x).any(axis=1)] if x.size else x
    if len(x) == 0:
        return {}
    out: dict[str, Any] = {
        "min": x.min(0).tolist(),
        "max": x.max(0).tolist(),
        "mean": x.mean(0).tolist(),
        "std": x.std(0).tolist(),
        "count": [len(x)],
    }
    qs = np.quantile(x, QUANTILES, axis=0)
    for q, row in zip(QUANTILES, qs):
        out[f"q{round(q * 100):02d}"] = row.tolist()
    return out


def merge_stats(parts: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Combine per-episode statistics (exact for min, max, mean, std, count; quantiles weighted by count)."""
    parts = [p for p in parts if p]
    if not parts:
        return {}
    n = np.array([p["count"][0] for p in parts], dtype=np.float64)
    w = (n / n.sum()).reshape(-1, *([1] * np.asarray(parts[0]["mean"]).ndim))
    mean = np.sum([np.asarray(p["mean"]) for p in parts] * w, axis=0)
    second = np.sum([(np.asarray(p["std"]) ** 2 + np.asarray(p["mean"]) ** 2) for p in parts] * w, axis=0)
    out = {
        "min": np.min([p["min"] for p in parts], axis=0).tolist(),
        "max": np.max([p["max"] for p in parts], axis=0).tolist(),
        "mean": mean.tolist(),
        "std": np.sqrt(np.maximum(second - mean**2, 0.0)).tolist(),
        "count": [int(n.sum())],
    }
    for q in QUANTILES:
        key = f"q{round(q * 100):02d}"
        out[key] = np.sum([np.asarray(p[key]) for p in parts] * w, axis=0).tolist()
    return out


def frame_table(
    ep: Episode,
    episode_index: int,
    start_index: int,
    task_ids: Mapping[str, int],
    fps: int,
    float_keys: Sequence[str],
    dims: Mapping[str, int],
    language: bool,
) -> pa.Table:
    """One episode's rows of ``data/*.parquet``. Float features the episode lacks are null."""
    n = ep.length
    cols: dict[str, pa.Array] = {}
    for key in float_keys:
        d = dims[key]
        if key in ep.columns:
            flat = pa.array(np.asarray(ep.columns[key], dtype=np.float32).reshape(n * d))
            cols[key] = pa.FixedSizeListArray.from_arrays(flat, d)
        else:
            cols[key] = pa.nulls(n, pa.list_(pa.float32(), d))
    cols["timestamp"] = pa.array(np.arange(n, dtype=np.float32) / fps)
    cols["frame_index"] = pa.array(np.arange(n, dtype=np.int64))
    cols["episode_index"] = pa.array(np.full(n, episode_index, dtype=np.int64))
    cols["index"] = pa.array(np.arange(start_index, start_index + n, dtype=np.int64))
    cols["task_index"] = pa.array(np.array([task_ids[t] for t in ep.tasks], dtype=np.int64))
    cols["request.live"] = pa.array(np.asarray(ep.columns["request.live"], dtype=bool))
    cols["action.label"] = pa.array(np.asarray(ep.columns["action.label"], dtype=bool))
    for key in REQUEST_INT:
        cols[key] = pa.array(np.asarray(ep.columns[key], dtype=np.int64))
    for key in REQUEST_STR:
        cols[key] = pa.array(ep.strings[key], type=pa.string())
    if language:
        rows = ep.language or []
        cols[LANGUAGE_PERSISTENT] = pa.array([rows] * n, type=pa.list_(persistent_row_type()))
    return pa.table(cols)


def feature_info(
    float_keys: Sequence[str],
    dims: Mapping[str, int],
    names: Mapping[str, list[str]],
    cameras: Mapping[str, tuple[int, ...]],
    fps: int,
    codec: str,
    language: bool,
    pix_fmt: str = "yuv420p",
) -> dict[str, Any]:
    """``info.json`` ``features``."""
    feats: dict[str, Any] = {}
    for key in float_keys:
        feats[key] = {"dtype": "float32", "shape": [dims[key]], "names": names.get(key)}
    for cam, shape in cameras.items():
        feats[cam] = {
            "dtype": "video",
            "shape": list(shape),
            "names": ["height", "width", "channels"],
            "info": {
                "video.height": shape[0],
                "video.width": shape[1],
                "video.codec": codec,
                "video.pix_fmt": pix_fmt,
                "video.is_depth_map": False,
                "video.fps": fps,
                "video.channels": shape[2],
                "has_audio": False,
            },
        }
    for key in ("timestamp",):
        feats[key] = {"dtype": "float32", "shape": [1], "names": None}
    for key in ("frame_index", "episode_index", "index", "task_index", *REQUEST_INT):
        feats[key] = {"dtype": "int64", "shape": [1], "names": None}
    feats["request.live"] = {"dtype": "bool", "shape": [1], "names": None}
    feats["action.label"] = {"dtype": "bool", "shape": [1], "names": None}  # false: the learner's chunk (DAgger), not a label
    for key in REQUEST_STR:
        feats[key] = {"dtype": "string", "shape": [1], "names": None}
    if language:
        feats[LANGUAGE_PERSISTENT] = {"dtype": "language", "shape": [1], "names": None}
    return feats


def write_video(path: Path, frames: np.ndarray, fps: int, codec: str = "libx264", pix_fmt: str = "yuv420p") -> None:
    """Encode ``frames`` (N, H, W, 3) uint8 as an mp4 (``pix_fmt``: yuv420p, what lerobot writes, halves the colour
    resolution, which blurs an object a few pixels wide; yuv444p keeps it); written to a temporary name, then renamed."""
    import av

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.mp4")
    with av.open(str(tmp), mode="w") as container:
        stream = container.add_stream(codec, rate=fps)
        stream.height, stream.width = int(frames.shape[1]), int(frames.shape[2])
        stream.pix_fmt = pix_fmt
        if codec == "libx264":
            stream.options = {"crf": "18", "g": "2"}
        for frame in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(frame), format="rgb24")):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    tmp.replace(path)


def read_video(path: Path) -> np.ndarray:
    """Decode every frame of an mp4 as (N, H, W, 3) uint8."""
    import av

    with av.open(str(path)) as container:
        return np.stack([f.to_ndarray(format="rgb24") for f in container.decode(video=0)])


# ------------------------------------------------------------------ reading back


@dataclass
class LeRobotDataset:
    """A dataset read back and checked: info, stats, tasks, the episodes table and the frames table."""

    root: Path
    info: dict[str, Any]
    stats: dict[str, Any]
    tasks: list[str]  # by task_index
    episodes: pa.Table
    frames: pa.Table

    def column(self, key: str) -> np.ndarray:
        """A float feature as (N, D) float32, NaN where an episode lacks it."""
        col = self.frames.column(key).combine_chunks()
        d = int(self.info["features"][key]["shape"][0])
        flat = col.flatten().to_numpy(zero_copy_only=False).astype(np.float32)
        out = np.full((len(col), d), np.nan, dtype=np.float32)
        valid = col.is_valid().to_numpy(zero_copy_only=False)
        out[valid] = flat.reshape(-1, d) if flat.size else flat.reshape(0, d)
        return out

    def labels(self) -> np.ndarray:
        """Per frame: its action is a label (false: a DAgger learner's chunk). Datasets from before the column: all."""
        if "action.label" not in self.frames.column_names:
            return np.ones(self.frames.num_rows, dtype=bool)
        return self.frames.column("action.label").to_numpy(zero_copy_only=False).astype(bool)

    def video(self, camera: str, episode: int) -> np.ndarray:
        """An episode's frames of ``camera``."""
        row = self.episodes.slice(episode, 1).to_pylist()[0]
        rel = self.info["video_path"].format(
            video_key=camera, chunk_index=row[f"videos/{camera}/chunk_index"], file_index=row[f"videos/{camera}/file_index"]
        )
        return read_video(self.root / rel)


def _fail(path: Path, field: str, what: str, hint: str = "rebuild it with `esk dataset build RUN_DIR... out=DIR`") -> ConfigError:
    return ConfigError(str(path), f"{field}: {what}", hint=hint)


def _read_parquet(path: Path, field: str) -> pa.Table:
    if not path.is_file():
        raise _fail(path, field, "missing")
    try:
        return pq.read_table(path)
    except (pa.ArrowException, OSError) as e:
        raise _fail(path, field, f"not a readable parquet file ({str(e).splitlines()[0][:120]})") from None


def open_dataset(root: str | Path, *, load_frames: bool = True) -> LeRobotDataset:
    """Read and check a dataset; any missing, truncated or inconsistent part raises a one-line ConfigError naming file and field."""
    root = Path(root)
    info_path = root / "meta" / "info.json"
    if not root.is_dir():
        raise _fail(root, "data", "no such dataset directory", hint="pass data=DIR of a dataset written by `esk dataset build`")
    if not info_path.is_file():
        raise _fail(info_path, "info", "missing (not a LeRobot dataset)")
    try:
        info = json.loads(info_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise _fail(info_path, "info", f"not valid JSON ({e})") from None
    for field in ("codebase_version", "fps", "total_episodes", "total_frames", "features", "data_path"):
        if field not in info:
            raise _fail(info_path, field, "missing")
    if info["codebase_version"] != CODEBASE_VERSION:
        raise _fail(info_path, "codebase_version", f"is {info['codebase_version']!r}, expected {CODEBASE_VERSION!r}")
    for key in ("action", "task_index", "episode_index", "index"):
        if key not in info["features"]:
            raise _fail(info_path, f"features.{key}", "missing")
    stats_path = root / "meta" / "stats.json"
    try:
        stats = json.loads(stats_path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise _fail(stats_path, "stats", "missing") from None
    except (OSError, ValueError) as e:
        raise _fail(stats_path, "stats", f"not valid JSON ({e})") from None
    tasks_table = _read_parquet(root / "meta" / "tasks.parquet", "tasks")
    if "task_index" not in tasks_table.column_names:
        raise _fail(root / "meta" / "tasks.parquet", "task_index", "missing column")
    index_col = next((c for c in tasks_table.column_names if c != "task_index"), None)
    if index_col is None:
        raise _fail(root / "meta" / "tasks.parquet", "task", "no task strings")
    order = np.argsort(tasks_table.column("task_index").to_numpy())
    tasks = [tasks_table.column(index_col).to_pylist()[i] for i in order]
    ep_dir = root / "meta" / "episodes"
    ep_files = sorted(ep_dir.glob("chunk-*/file-*.parquet"))
    if not ep_files:
        raise _fail(ep_dir, "episodes", "no episode files")
    episodes = pa.concat_tables([_read_parquet(p, "episodes") for p in ep_files])
    if episodes.num_rows != info["total_episodes"]:
        raise _fail(ep_dir, "total_episodes", f"info.json says {info['total_episodes']}, the episode files hold {episodes.num_rows}")
    for col in ("episode_index", "length", "dataset_from_index", "dataset_to_index", "data/chunk_index", "data/file_index"):
        if col not in episodes.column_names:
            raise _fail(ep_files[0], col, "missing column")
    lengths = episodes.column("length").to_numpy()
    if int(lengths.sum()) != info["total_frames"]:
        raise _fail(ep_dir, "length", f"episode lengths sum to {int(lengths.sum())}, info.json total_frames is {info['total_frames']}")
    frames = pa.table({})
    if load_frames:
        files = sorted(
            {(c, f) for c, f in zip(episodes.column("data/chunk_index").to_pylist(), episodes.column("data/file_index").to_pylist())}
        )
        parts = []
        for c, f in files:
            path = root / info["data_path"].format(chunk_index=c, file_index=f)
            table = _read_parquet(path, "data")
            for key in info["features"]:
                if info["features"][key]["dtype"] != "video" and key not in table.column_names:
                    raise _fail(path, key, "column missing (declared in meta/info.json features)")
            parts.append(table)
        frames = pa.concat_tables(parts) if parts else frames
        if frames.num_rows != info["total_frames"]:
            raise _fail(
                root / "data",
                "total_frames",
                f"the data files hold {frames.num_rows} frames, info.json says {info['total_frames']} (truncated?)",
            )
        idx = frames.column("index").to_numpy()
        if not np.array_equal(idx, np.arange(len(idx))):
            raise _fail(root / "data", "index", "frame indices are not 0..N-1 in order")
        bad = frames.column("task_index").to_numpy()
        if len(bad) and (bad.min() < 0 or bad.max() >= len(tasks)):
            raise _fail(root / "data", "task_index", f"refers to a task outside meta/tasks.parquet ({len(tasks)} tasks)")
        action = info["features"]["action"]
        if frames.schema.field("action").type != pa.list_(pa.float32(), int(action["shape"][0])):
            raise _fail(
                root / "data", "action", f"type {frames.schema.field('action').type} does not match info.json shape {action['shape']}"
            )
    for key, feat in info["features"].items():
        if feat["dtype"] == "video":
            for c, f in zip(
                episodes.column(f"videos/{key}/chunk_index").to_pylist(), episodes.column(f"videos/{key}/file_index").to_pylist()
            ):
                path = root / info["video_path"].format(video_key=key, chunk_index=c, file_index=f)
                if not path.is_file():
                    raise _fail(path, key, "video file missing")
    return LeRobotDataset(root, info, stats, tasks, episodes, frames)


def write_tasks(path: Path, tasks: Iterable[str]) -> None:
    """``meta/tasks.parquet``: the task string is the (pandas) index, column ``task_index``."""
    tasks = list(tasks)
    table = pa.table(
        {"task_index": pa.array(np.arange(len(tasks), dtype=np.int64)), "__index_level_0__": pa.array(tasks, type=pa.string())}
    )
    pandas_meta = {
        "index_columns": ["__index_level_0__"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": None},
            {"name": "task", "field_name": "__index_level_0__", "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }
    table = table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path)
