"""``actor=openpi``: an actor behind a policy server speaking the OpenPI websocket protocol.

Each ``act`` sends one msgpack observation frame and waits for the reply that answers *it*: the request id
rides along as ``esk/request_id``; a server that echoes it (``esk serve``) lets us drop a late reply to an
earlier request, and with one that does not (upstream OpenPI) replies pair by order — so after any timeout
the connection is closed and the next request starts on a fresh one, where no late reply can arrive.
Transport failures are retried a bounded number of times with exponential backoff; what still fails is an
:class:`~engine.errors.InfraFailure` (``actor_unavailable``, the cause code in its evidence), never a chunk.
"""

from __future__ import annotations

import http.client
import inspect
import logging
import time
from collections.abc import Mapping
from typing import Any

import numpy as np
import websockets.exceptions
import websockets.sync.client
from websockets.protocol import State

from engine import ActRequest, InfraFailure
from engine.types import ActReply
from remote import protocol as P
from remote.calls import Recorder
from remote.codec import FrameError, packb, unpackb
from remote.mapping import map_actions, map_observation
from remote.params import OpenPIParams, Prompt
from remote.world import encode_world

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

#: websockets ≥ 16 asks ``connect`` to say it returns the connection directly (older ones lack the flag)
_LEGACY = {"legacy": True} if "legacy" in inspect.signature(websockets.sync.client.connect).parameters else {}


class RemoteError(Exception):
    """One failed exchange, by cause code; ``transient`` ones are worth a retry on a fresh connection."""

    def __init__(self, code: str, message: str, transient: bool) -> None:
        super().__init__(message)
        self.code, self.transient = code, transient


class OpenPIActor(Recorder):
    """A websocket client for an OpenPI policy server (``esk serve`` or upstream ``serve_policy.py``)."""

    def __init__(self, params: OpenPIParams, action_dim: int) -> None:
        super().__init__()
        self.params = params
        self.horizon = params.horizon
        self.action_dim = int(action_dim)
        host = params.host if params.host.startswith("ws") else f"ws://{params.host}"
        self.uri = host if params.port is None else f"{host}:{params.port}"
        self.model_name = self.uri
        self.metadata: dict[str, Any] = {}
        self.stale_replies = 0
        self._ws: Any = None
        self._next_id = 0

    # ------------------------------------------------------------ Actor protocol

    @property
    def needs_world(self) -> bool:
        """Send privileged state when configured to, or when the server's metadata asks for it."""
        if self.params.send_world is not None:
            return self.params.send_world
        return bool(self.metadata.get(P.META_NEEDS_WORLD, False))

    def available(self) -> bool:
        """Preflight: connected, or a fresh connection passed the health check and the metadata check."""
        try:
            self._connection()
            return True
        except RemoteError as e:
            log.info("policy server %s unavailable: %s", self.uri, e)
            return False

    def reset(self, seed: int) -> None:
        """A new episode: nothing carries over but the connection."""

    def act(self, request: ActRequest) -> ActReply:
        """The chunk answering ``request``, as an ``ActReply`` carrying the id of the request it answers."""
        rid = request.request_id
        if not rid:  # a request built outside the runtime: number it ourselves
            self._next_id += 1
            rid = self._next_id
        t0 = time.perf_counter()
        if not self.metadata:
            self.available()  # what to send depends on the metadata (a failure here is retried below)
        summary: dict[str, Any] = {"request_id": rid, "horizon": request.horizon}
        try:
            frame = packb(self._observation(request, rid))
        except (KeyError, FrameError, TypeError) as e:
            raise InfraFailure("actor_unavailable", f"remote_request: {e}", cause="remote_request") from e
        summary["bytes"] = len(frame)
        reply, attempts, errors = self._exchange(frame, rid, summary, t0)
        try:
            actions = map_actions(reply, self.params.action, request.horizon)
        except ValueError as e:
            self._fail(summary, t0, attempts, RemoteError("remote_protocol", str(e), False))
        timing = reply.get("server_timing")
        self.record(
            summary,
            reply={
                "actions": f"{actions.dtype}{list(actions.shape)}",
                "server_timing": timing if isinstance(timing, dict) else None,
                "retried": errors,
            },
            seconds=time.perf_counter() - t0,
            attempts=attempts,
        )
        return ActReply(actions, rid, {"server_timing": timing} if isinstance(timing, dict) else {})

    def close(self) -> None:
        """Close the connection."""
        self._drop()

    # ------------------------------------------------------------ exchange

    def _exchange(self, frame: bytes, rid: int, summary: dict[str, Any], t0: float) -> tuple[dict[str, Any], int, list[str]]:
        p, errors = self.params, []
        for attempt in range(p.retries + 1):
            if attempt:
                time.sleep(p.backoff_s * 2 ** (attempt - 1))
            try:
                ws = self._connection()
                try:
                    ws.send(frame)
                except websockets.exceptions.ConnectionClosed as e:
                    raise RemoteError("remote_closed", f"connection closed while sending ({e})", True) from None
                return self._await(ws, rid), attempt + 1, errors
            except RemoteError as e:
                self._drop()  # a late reply must never be read as the next request's answer
                errors.append(e.code)
                if not e.transient or attempt == p.retries:
                    self._fail(summary, t0, attempt + 1, e)
        raise AssertionError("unreachable")

    def _await(self, ws: Any, rid: int) -> dict[str, Any]:
        deadline = time.monotonic() + self.params.timeout_s
        while True:
            remaining = deadline - time.monotonic()
            try:
                if remaining <= 0:
                    raise TimeoutError
                message = ws.recv(timeout=remaining)
            except TimeoutError:
                raise RemoteError("remote_timeout", f"no reply within {self.params.timeout_s} s", True) from None
            except websockets.exceptions.ConnectionClosed as e:
                too_big = any(f is not None and f.code == 1009 for f in (e.rcvd, e.sent))  # a frame over a size limit
                code = "remote_protocol" if too_big else "remote_closed"
                raise RemoteError(code, f"connection closed ({e})", code == "remote_closed") from None
            if isinstance(message, str):
                raise RemoteError("remote_error", f"the server reported an error: {message[:500]}", False)
            try:
                reply = unpackb(message)
            except FrameError as e:
                raise RemoteError("remote_protocol", str(e), False) from None
            if not isinstance(reply, dict):
                raise RemoteError("remote_protocol", f"reply is a {type(reply).__name__}, not a map", False)
            echoed = reply.get(P.REQUEST_ID)
            if echoed is not None and echoed != rid:
                self.stale_replies += 1  # answers an earlier request: drop it, keep waiting for ours
                self.record({"request_id": rid}, reply={"stale_reply_for": echoed}, error="remote_stale_reply")
                continue
            return reply

    def _fail(self, summary: dict[str, Any], t0: float, attempts: int, e: RemoteError) -> None:
        self.record(summary, reply=str(e), seconds=time.perf_counter() - t0, attempts=attempts, error=e.code)
        raise InfraFailure("actor_unavailable", f"{e.code}: {e}", cause=e.code, server=self.uri)

    # ------------------------------------------------------------ connection

    def _connection(self) -> Any:
        if self._ws is not None:
            if self._ws.state is State.OPEN:
                return self._ws
            self._drop()  # the server went away since the last exchange
        p, t0 = self.params, time.perf_counter()
        try:
            self._health()
            key = p.key()
            ws = websockets.sync.client.connect(
                self.uri,
                open_timeout=p.connect_timeout_s,
                close_timeout=1.0,
                max_size=int(p.max_frame_mb * 2**20),
                compression=None,
                proxy=None,
                additional_headers={"Authorization": f"Api-Key {key}"} if key else None,
                **_LEGACY,
            )
            try:
                metadata = unpackb(ws.recv(timeout=p.connect_timeout_s))
            except (TimeoutError, FrameError, websockets.exceptions.ConnectionClosed) as e:
                ws.close()
                raise RemoteError("remote_protocol", f"no valid metadata frame on connect ({type(e).__name__}: {e})", False) from None
            if not isinstance(metadata, dict):
                ws.close()
                raise RemoteError("remote_protocol", "the metadata frame is not a map", False)
            self._check(metadata, ws)
        except RemoteError as e:
            self.record({"connect": self.uri}, reply=str(e), seconds=time.perf_counter() - t0, error=e.code)
            raise
        except websockets.exceptions.InvalidStatus as e:
            code = "remote_auth" if e.response.status_code in (401, 403) else "remote_unreachable"
            self.record({"connect": self.uri}, reply=str(e), seconds=time.perf_counter() - t0, error=code)
            raise RemoteError(code, f"handshake refused: HTTP {e.response.status_code}", False) from None
        except (OSError, TimeoutError, websockets.exceptions.WebSocketException) as e:
            self.record({"connect": self.uri}, reply=str(e), seconds=time.perf_counter() - t0, error="remote_unreachable")
            raise RemoteError("remote_unreachable", f"cannot connect to {self.uri}: {type(e).__name__}: {e}", True) from None
        self.metadata, self._ws = metadata, ws
        self.record(
            {"connect": self.uri},
            reply={k: v for k, v in metadata.items() if isinstance(v, str | int | float | bool)},
            seconds=time.perf_counter() - t0,
        )
        return ws

    def _health(self) -> None:
        path = self.params.health_path
        if path is None:
            return
        host, _, port = self.uri.split("://", 1)[-1].partition(":")
        conn = http.client.HTTPConnection(host, int(port.split("/")[0] or 80), timeout=self.params.connect_timeout_s)
        try:
            conn.request("GET", path)
            status = conn.getresponse().status
        finally:
            conn.close()
        if status != 200:
            raise RemoteError("remote_unhealthy", f"GET {path} answered {status}", True)

    def _check(self, metadata: dict[str, Any], ws: Any) -> None:
        """The server's declared action layout must fit ours before the first chunk."""
        dim = metadata.get(P.ACTION_DIM)
        dims = self.params.action.dims
        problem = None
        if isinstance(dim, int):
            if dims is None and dim != self.action_dim:
                problem = f"the server's actions have {dim} dims, ours {self.action_dim} (map them with actor.action.dims)"
            elif dims is not None and (len(dims) != self.action_dim or max(dims) >= dim):
                problem = f"actor.action.dims {dims} do not map the server's {dim} dims onto our {self.action_dim}"
        horizon = metadata.get(P.ACTION_HORIZON)
        if problem is None and isinstance(horizon, int) and horizon < self.horizon:
            problem = f"the server's chunks hold {horizon} actions, actor.horizon asks {self.horizon}"
        if problem is not None:
            ws.close()
            raise RemoteError("remote_metadata", problem, False)

    def _drop(self) -> None:
        ws, self._ws = self._ws, None
        if ws is not None:
            try:
                ws.close()
            except Exception as e:  # noqa: BLE001 - closing a broken connection may fail any way it likes
                log.debug("closing %s: %s", self.uri, e)

    # ------------------------------------------------------------ request

    def _observation(self, request: ActRequest, rid: int) -> dict[str, Any]:
        subgoal = request.subgoal.text if request.subgoal is not None else None
        prompt = subgoal if self.params.prompt is Prompt.subgoal and subgoal is not None else request.instruction
        obs = map_observation(request.observation, self.params.observation, prompt)
        obs.update(
            {
                P.REQUEST_ID: rid,
                P.HORIZON: request.horizon,
                P.INSTRUCTION: request.instruction,
                P.SUBGOAL: subgoal,
                P.PLAN: [s.text for s in request.plan],
                P.SUBGOAL_INDEX: request.subgoal_index,
                P.CHUNKS_ON_SUBGOAL: request.chunks_on_subgoal,
            }
        )
        for key, name in ((P.TASK, "task"), (P.ENTITIES, "entities")):  # fields newer requests carry
            value = getattr(request, name, None)
            if value:
                obs[key] = {k: list(v) for k, v in value.items()} if isinstance(value, Mapping) else value
        send_obs = self.params.send_observation
        if send_obs if send_obs is not None else bool(self.metadata.get(P.META_NEEDS_OBSERVATION, False)):
            obs[P.OBSERVATION] = {k: np.asarray(v) for k, v in request.observation.items()}
        if self.needs_world and request.world is not None:
            obs[P.WORLD] = encode_world(request.world)
        return obs


def numpy_chunk(reply: Any) -> np.ndarray:
    """The action array of an ``act`` result (a bare array or an ``ActReply``)."""
    return np.asarray(getattr(reply, "actions", reply))
