"""A policy server speaking the OpenPI websocket protocol in front of any of our actors.

On connect it sends its metadata (a msgpack map); every binary observation frame is answered with
``{"actions": (H, D) array, "server_timing": {...}}`` plus the request id the client sent, echoed; a request
it cannot serve gets a text frame with one line saying why, and the connection is closed (as upstream
does). ``GET /healthz`` answers ``OK``. Binds 127.0.0.1 unless told otherwise; an API key, if set, is
checked in constant time; frames above ``max_frame_bytes`` are refused; nothing received is unpickled.
"""

from __future__ import annotations

import dataclasses
import hmac
import logging
import threading
import time
from http import HTTPStatus
from typing import Any, Self

import numpy as np
import websockets.exceptions
import websockets.sync.server

from engine import ActRequest, Subgoal
from remote import protocol as P
from remote.codec import packb, unpackb
from remote.world import decode_world

log = logging.getLogger(__name__)
log.addHandler(logging.NullHandler())

_REQUEST_FIELDS = {f.name for f in dataclasses.fields(ActRequest)}


class BadRequest(ValueError):
    """An observation this server cannot turn into a request for its actor."""


class PolicyServer:
    """Serve ``actor`` over websocket; ``metadata`` goes to every client on connect."""

    def __init__(
        self,
        actor: Any,
        metadata: dict[str, Any],
        *,
        host: str = "127.0.0.1",
        port: int = 8000,
        api_key: str | None = None,
        max_frame_bytes: int = 64 * 2**20,
        horizon: int = 16,
        action_spec: Any = None,
        task: str = "",
    ) -> None:
        self.actor = actor
        self.metadata = {
            **metadata,
            P.META_SERVER: "embodiedskills",
            P.META_NEEDS_WORLD: bool(getattr(actor, "needs_world", False)),
            P.META_NEEDS_OBSERVATION: True,
        }
        self.host, self.port = host, port
        self.horizon = int(horizon)
        self.action_spec, self.task = action_spec, task  # the served actor's env: what requests carry about it
        self._key = api_key.encode() if api_key else None
        self._max = int(max_frame_bytes)
        self._lock = threading.Lock()  # actors are not thread-safe; one request at a time
        self._server: Any = None
        self._thread: threading.Thread | None = None
        self.served = 0

    # ------------------------------------------------------------ lifecycle

    def start(self) -> int:
        """Listen (in a background thread); return the bound port (``port=0`` picks a free one)."""
        self._server = websockets.sync.server.serve(
            self._handle,
            self.host,
            self.port,
            compression=None,
            max_size=self._max,
            process_request=self._process_request,
            server_header=None,
        )
        self.port = self._server.socket.getsockname()[1]
        self._thread = threading.Thread(target=self._server.serve_forever, name="esk-policy-server", daemon=True)
        self._thread.start()
        return self.port

    def stop(self) -> None:
        """Stop listening and close every connection."""
        if self._server is not None:
            self._server.shutdown()
            self._server = None
        if self._thread is not None:
            self._thread.join(timeout=5)
            self._thread = None

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------ protocol

    def _process_request(self, connection: Any, request: Any) -> Any:
        if request.path == "/healthz":
            return connection.respond(HTTPStatus.OK, "OK\n")
        if self._key is not None:
            given = request.headers.get("Authorization", "").encode()
            if not hmac.compare_digest(given, b"Api-Key " + self._key):
                return connection.respond(HTTPStatus.UNAUTHORIZED, "missing or wrong API key\n")
        return None

    def _handle(self, ws: Any) -> None:
        try:
            ws.send(packb(self.metadata))
            while True:
                frames = self.frames(ws.recv())
                if not frames:  # (test doubles only) hang up without an answer
                    ws.close()
                    return
                for frame in frames:
                    ws.send(frame)
                if isinstance(frames[-1], str):
                    ws.close(1011, "bad request; see the previous frame")
                    return
        except websockets.exceptions.ConnectionClosed:
            return

    def frames(self, message: Any) -> list[bytes | str]:
        """The frames answering one observation frame (one, for this server)."""
        return [self.reply(message)]

    def reply(self, message: Any) -> bytes | str:
        """The frame answering one observation frame (a text frame for a request that cannot be served)."""
        t0 = time.perf_counter()
        try:
            obs = unpackb(message)
            if not isinstance(obs, dict):
                raise BadRequest(f"an observation must be a map, got {type(obs).__name__}")
            rid = obs.get(P.REQUEST_ID)
            request = self.request(obs)
            with self._lock:
                result = self.actor.act(request)
            actions = np.asarray(getattr(result, "actions", result))
        except Exception as e:  # noqa: BLE001 - a request that cannot be served is answered, and the server goes on
            log.info("refused a request: %s: %s", type(e).__name__, e)
            return f"error: {type(e).__name__}: {e}"
        self.served += 1
        out: dict[str, Any] = {"actions": actions, "server_timing": {"infer_ms": (time.perf_counter() - t0) * 1000}}
        if rid is not None:
            out[P.REQUEST_ID] = rid
        return packb(out)

    def request(self, obs: dict[str, Any]) -> ActRequest:
        """Rebuild our actor's request: our keys when the client sent them, LIBERO-style keys otherwise."""
        observation = obs.get(P.OBSERVATION)
        if not isinstance(observation, dict):
            observation = {k: v for k, v in obs.items() if isinstance(v, np.ndarray) and not k.startswith("esk/")}
        world = decode_world(obs[P.WORLD]) if obs.get(P.WORLD) is not None else None
        if getattr(self.actor, "needs_world", False) and world is None:
            raise BadRequest(f"this server's actor plans from privileged state: send it as '{P.WORLD}'")
        prompt = obs.get("prompt")
        subgoal = obs.get(P.SUBGOAL, prompt)
        instruction = obs.get(P.INSTRUCTION) or (prompt if isinstance(prompt, str) else "")
        horizon = obs.get(P.HORIZON, self.horizon)
        if not isinstance(horizon, int) or horizon <= 0:
            raise BadRequest(f"'{P.HORIZON}' must be a positive int, got {horizon!r}")
        plan = obs.get(P.PLAN) or []
        kwargs: dict[str, Any] = {
            "instruction": str(instruction),
            "subgoal": Subgoal.parse(subgoal) if isinstance(subgoal, str) and subgoal.strip() else None,
            "observation": {k: v for k, v in observation.items() if isinstance(v, np.ndarray)},
            "horizon": horizon,
            "world": world,
            "plan": tuple(Subgoal.parse(t) for t in plan if isinstance(t, str)),
        }
        for name, key in (("request_id", P.REQUEST_ID), ("subgoal_index", P.SUBGOAL_INDEX), ("chunks_on_subgoal", P.CHUNKS_ON_SUBGOAL)):
            if name in _REQUEST_FIELDS and isinstance(obs.get(key), int):
                kwargs[name] = obs[key]
        if "task" in _REQUEST_FIELDS:
            kwargs["task"] = str(obs.get(P.TASK) or self.task)
        if "action_spec" in _REQUEST_FIELDS and self.action_spec is not None:
            kwargs["action_spec"] = self.action_spec
        entities = obs.get(P.ENTITIES)
        if "entities" in _REQUEST_FIELDS and isinstance(entities, dict):
            kwargs["entities"] = {str(k): tuple(str(x) for x in v) for k, v in entities.items() if isinstance(v, list)}
        return ActRequest(**kwargs)


def metadata_for(actor: Any, action_spec: Any, *, task: str = "", actor_name: str = "") -> dict[str, Any]:
    """What clients learn on connect: the action layout (``action_horizon`` is left out: any H is served)."""
    return {
        P.ACTION_DIM: int(action_spec.dim),
        "esk/horizon": int(getattr(actor, "horizon", 16)),  # a default: clients ask for any horizon per request
        "action_type": action_spec.action_type,
        "esk/task": task,
        "esk/actor": actor_name,
    }
