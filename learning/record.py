"""Record what the actor was given and what the env executed, as the loop runs (``esk collect``).

:class:`RecordingActor` wraps any actor and keeps every live :class:`~engine.types.ActRequest` (all
fields but the privileged ``world``) with the chunk it answered. :class:`RecordingEnv` wraps the env and keeps
one *frame* per executed control step: the observation before the action and the action. A frame's
request fields are those of the request whose chunk it executes; the first frame of a chunk holds that very
request's observation, the others the sensors read just before their step (plus the request's readings the
sensors lack: what the loop remembered). Nothing is re-derived from privileged state.

When the env's observations carry no object poses (``env.vision=true``, ``prop_features`` off), each frame also
records the objects' true poses (``frame/privileged/<object>/position``, ``.../yaw``) and the regions' centres
(``frame/privileged/<region>/position``, yaw 0: a reach target, a zone, a remembered place, the zone a memory alias
stands for) from ``env.world()``: *training targets only* (a vision actor's auxiliary pose loss), never part of a
request or a model input.
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

#: The request fields a frame carries (everything an actor sees except the observation and ``world``).
REQUEST_FIELDS = ("instruction", "subgoal", "subgoal_index", "chunks_on_subgoal", "horizon", "task", "plan", "entities")


def request_record(request: Any) -> dict[str, Any]:
    """An ``ActRequest``'s plain fields as JSON-ready values (``world`` is dropped: it is privileged)."""
    sub = request.subgoal
    return {
        "instruction": request.instruction,
        "subgoal": sub.text if sub is not None else None,
        "subgoal_index": int(getattr(request, "subgoal_index", -1)),
        "chunks_on_subgoal": int(getattr(request, "chunks_on_subgoal", 0)),
        "horizon": int(request.horizon),
        "task": str(getattr(request, "task", "")),
        "plan": [s.text for s in request.plan],
        "entities": {k: list(v) for k, v in dict(getattr(request, "entities", {}) or {}).items()},
    }


@dataclass
class EpisodeRecording:
    """The live requests and executed frames of one episode."""

    requests: list[dict[str, Any]] = field(default_factory=list)
    request_obs: list[dict[str, np.ndarray]] = field(default_factory=list)
    request_steps: list[int] = field(default_factory=list)
    chunks: list[np.ndarray] = field(default_factory=list)
    frame_obs: list[dict[str, np.ndarray]] = field(default_factory=list)
    frame_actions: list[np.ndarray] = field(default_factory=list)
    frame_steps: list[int] = field(default_factory=list)
    frame_request: list[int] = field(default_factory=list)
    frame_privileged: list[dict[str, np.ndarray]] = field(default_factory=list)
    labels: list[bool] = field(default_factory=list)  # per request: its executed chunk is a label (the teacher's, or a demonstration)
    _fresh: bool = False  # the next step is the first of the latest request's chunk

    def save(self, path: Path, meta: Mapping[str, Any]) -> None:
        """Write ``path`` (``.npz``) atomically: arrays by name plus one JSON string of metadata."""
        arrays: dict[str, np.ndarray] = {
            "frame/action": np.asarray(self.frame_actions, dtype=np.float32).reshape(len(self.frame_actions), -1),
            "frame/step": np.asarray(self.frame_steps, dtype=np.int64),
            "frame/request": np.asarray(self.frame_request, dtype=np.int64),
            "request/step": np.asarray(self.request_steps, dtype=np.int64),
            "request/label": np.asarray(self.labels, dtype=bool),
        }
        for prefix, rows in (
            ("frame/obs/", self.frame_obs),
            ("request/obs/", self.request_obs),
            ("frame/privileged/", self.frame_privileged),
        ):
            for key in sorted(rows[0]) if rows else ():
                arrays[prefix + key] = np.stack([np.asarray(r[key]) for r in rows])
        for i, chunk in enumerate(self.chunks):
            arrays[f"request/chunk/{i}"] = np.asarray(chunk)
        info = {**meta, "requests": self.requests}
        arrays["meta"] = np.array(json.dumps(info))
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        with tmp.open("wb") as f:
            np.savez_compressed(f, **arrays)  # camera frames shrink ~5x (a two-camera sort_by_color episode: 61 -> 11 MB)
        os.replace(tmp, path)


class Recorder:
    """One recording per episode; the wrappers below fill the current one."""

    def __init__(self) -> None:
        self.episode = EpisodeRecording()

    def start(self) -> None:
        """Begin a new episode's recording."""
        self.episode = EpisodeRecording()


def _actions_of(reply: Any) -> Any:
    return getattr(reply, "actions", reply)  # an actor may answer an ActReply(actions, request_id)


class RecordingActor:
    """An actor wrapper that records each live request and the chunk returned for it.

    The chunk is a label unless the wrapped actor says otherwise (``labelled``: a :class:`learning.dagger.TeacherMix`
    that executed its learner's chunk).
    """

    def __init__(self, inner: Any, recorder: Recorder, env: Any) -> None:
        self.inner, self._rec, self._env = inner, recorder, env
        self.needs_world = bool(getattr(inner, "needs_world", False))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def act(self, request: Any) -> Any:
        """Record ``request``, ask the wrapped actor, record its chunk."""
        ep = self._rec.episode
        ep.requests.append(request_record(request))
        ep.request_obs.append({k: np.array(v, copy=True) for k, v in request.observation.items()})
        ep.request_steps.append(int(self._env.steps))
        reply = self.inner.act(request)
        ep.chunks.append(np.array(_actions_of(reply), dtype=np.float32))
        ep.labels.append(bool(getattr(self.inner, "labelled", True)))
        ep._fresh = True
        return reply

    def available(self) -> bool:
        """As the wrapped actor."""
        return bool(self.inner.available())


class RecordingEnv:
    """An env wrapper that records one frame (observation before the action, the action) per executed step."""

    def __init__(self, inner: Any, recorder: Recorder) -> None:
        self.inner, self._rec = inner, recorder

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    @property
    def steps(self) -> int:
        """As the wrapped env."""
        return self.inner.steps

    def reset(self, seed: int) -> None:
        """Reset the wrapped env and start a new recording."""
        self._rec.start()
        self.inner.reset(seed)

    def step(self, action: np.ndarray) -> None:
        """Record the frame, then step the wrapped env."""
        ep = self._rec.episode
        if not ep.requests:  # a step no request asked for (never in the loop): not a sample
            self.inner.step(action)
            return
        r = len(ep.requests) - 1
        if ep._fresh:
            obs = ep.request_obs[r]
        else:  # the sensors now, plus what the loop added to the request (its memory: constant within a chunk)
            obs = {k: np.array(v, copy=True) for k, v in _data(self.inner.observe()).items()}
            obs.update({k: v for k, v in ep.request_obs[r].items() if k not in obs})
        ep._fresh = False
        ep.frame_obs.append(obs)
        ep.frame_actions.append(np.array(action, dtype=np.float32))
        ep.frame_steps.append(int(self.inner.steps))
        ep.frame_request.append(r)
        if getattr(self.inner, "prop_features", True) is False and hasattr(self.inner, "world"):
            ep.frame_privileged.append(privileged_targets(self.inner.world()))
        self.inner.step(action)


def privileged_targets(world: Any) -> dict[str, np.ndarray]:
    """Each object's true position and yaw now, each region's centre with yaw 0 (a remembered place, ``box_start``,
    is a region), and each memory alias's (``cued_zone``) as the region it stands for: training targets of a vision
    actor's auxiliary loss, never an input."""
    out: dict[str, np.ndarray] = {}
    for name, body in sorted(world.objects.items()):
        out[f"{name}/position"] = np.asarray(body.pos, dtype=np.float32).reshape(3)
        out[f"{name}/yaw"] = np.asarray([body.yaw], dtype=np.float32)
    regions = {**world.regions, **{alias: world.regions[r] for alias, r in getattr(world, "aliases", {}).items() if r in world.regions}}
    for name, region in sorted(regions.items()):
        if name not in world.objects:
            out[f"{name}/position"] = np.asarray(region.center, dtype=np.float32).reshape(3)
            out[f"{name}/yaw"] = np.zeros(1, dtype=np.float32)
    return out


def _data(observation: Any) -> Mapping[str, np.ndarray]:
    return getattr(observation, "data", observation)  # an Observation (stamped) or a plain mapping


def load_recording(path: str | Path, keys: Collection[str] | None = None) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Read a recording back: (metadata with the request list, arrays by name); with ``keys``, those arrays only
    (each array is decompressed on its own: leaving the camera frames out skips most of the work)."""
    with np.load(Path(path), allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files if keys is None or k in keys or k == "meta"}
    meta = json.loads(str(arrays.pop("meta")))
    return meta, arrays


def array_headers(path: str | Path) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Each array of a recording by name: its shape and dtype, read from its header alone (no data is decompressed)."""
    out = {}
    with zipfile.ZipFile(Path(path)) as z:
        for name in z.namelist():
            with z.open(name) as f:
                version = np.lib.format.read_magic(f)
                read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                shape, _, dtype = read(f)
            out[name.removesuffix(".npy")] = (shape, dtype)
    return out
