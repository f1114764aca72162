"""Test doubles of remote models, with real sockets: a policy server that misbehaves on purpose, and an
OpenAI-compatible HTTP server that answers by reading the JSON schema it is sent.

:class:`FakeVLM` plays a model: for a decision schema it makes the rule scheduler's choice (the first
offered skill whose outputs Ψ lists as missing or STALE, else advance, else finish); for a plan schema it
returns the reference plan from the prompt; for a verdict schema the next scripted verdict. ``script``
(consumed one request at a time, then ``mode``) injects faults: ``not_json``, ``bad_schema``,
``inadmissible``, ``http_500``, ``slow``, ``drop``.
"""

from __future__ import annotations

import json
import re
import socket
import threading
import time
from collections import deque
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Self

import numpy as np

from remote import protocol as P
from remote.codec import packb, unpackb
from remote.server import PolicyServer

_ARTIFACT = re.compile(r"^  (\w+) v\d+ \((fresh|STALE),", re.MULTILINE)
_WRITES = re.compile(r"\(writes ([^)]*)\)$")


class FaultyPolicyServer(PolicyServer):
    """A real :class:`PolicyServer` whose first ``times`` replies (all, if None) carry ``fault``:
    ``slow`` (sleep ``delay`` first), ``garbage`` (bytes that are no msgpack), ``wrong_dim`` (two action
    dims short), ``error`` (a text frame), ``drop`` (hang up), ``stale_first`` (first a reply for the previous
    request id, then the right one), ``no_echo`` (no request id, like upstream)."""

    def __init__(
        self, actor: Any, metadata: dict[str, Any], fault: str, *, delay: float = 1.0, times: int | None = None, **kwargs: Any
    ) -> None:
        super().__init__(actor, metadata, **kwargs)
        self.fault, self.delay, self.left = fault, delay, times

    def _faulty(self) -> bool:
        if self.left is None:
            return True
        self.left -= 1
        return self.left >= 0

    def frames(self, message: Any) -> list[bytes | str]:
        """The real reply, spoiled as configured."""
        if not self._faulty():
            return super().frames(message)
        f = self.fault
        if f == "slow":
            time.sleep(self.delay)
        if f == "garbage":
            return [b"\xc1\xc1 not msgpack"]
        if f == "error":
            return ["error: RuntimeError: the model crashed"]
        if f == "drop":
            return []
        good = self.reply(message)
        if not isinstance(good, bytes) or f == "slow":
            return [good]
        reply = unpackb(good)
        if f == "wrong_dim":
            reply["actions"] = reply["actions"][:, :-2]
        elif f == "no_echo":
            reply.pop(P.REQUEST_ID, None)
        elif f == "stale_first" and isinstance(reply.get(P.REQUEST_ID), int):
            stale = {**reply, P.REQUEST_ID: reply[P.REQUEST_ID] - 1, "actions": np.full_like(reply["actions"], np.nan)}
            return [packb(stale), packb(reply)]
        return [packb(reply)]


class FakeVLM:
    """An OpenAI-compatible ``/v1/chat/completions`` server on 127.0.0.1 (a thread), for tests and benchmarks."""

    def __init__(
        self, *, mode: str = "ok", script: list[str] | None = None, verdicts: list[dict[str, Any]] | None = None, delay: float = 1.0
    ) -> None:
        self.mode, self.script, self.delay = mode, deque(script or ()), delay
        self.verdicts = deque(verdicts or ())
        self.requests: list[dict[str, Any]] = []
        self.headers: list[dict[str, str]] = []
        self._lock = threading.Lock()
        self._server = _QuietServer(("127.0.0.1", 0), self._handler())
        self.port = self._server.server_address[1]
        self.base_url = f"http://127.0.0.1:{self.port}/v1"
        self._thread = threading.Thread(target=self._server.serve_forever, daemon=True)

    def __enter__(self) -> Self:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._server.shutdown()
        self._server.server_close()

    def _next_mode(self) -> str:
        with self._lock:
            return self.script.popleft() if self.script else self.mode

    # ------------------------------------------------------------ the "model"

    def answer(self, body: dict[str, Any]) -> dict[str, Any]:
        """The JSON the model replies with, read off the schema (and the prompt) it was sent."""
        schema = _schema_of(body)
        props = schema.get("properties", {})
        prompt = _prompt_of(body)
        if "decision" in props:
            return {"decision": rule_choice(props["decision"]["anyOf"], prompt)}
        if "subgoals" in props:
            return {"subgoals": re.findall(r"^  \d+\. (.+)$", prompt.split("Reference plan:", 1)[-1], re.MULTILINE)}
        if "route" in props:
            with self._lock:
                return self.verdicts.popleft() if self.verdicts else {"route": "advance", "done": True, "failure": None}
        return {}

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        fake = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: Any) -> None:  # quiet
                pass

            def do_POST(self) -> None:
                body = json.loads(self.rfile.read(int(self.headers.get("Content-Length", 0))))
                fake.requests.append(body)
                fake.headers.append(dict(self.headers))
                mode = fake._next_mode()
                if mode == "drop":
                    self.connection.shutdown(socket.SHUT_RDWR)
                    self.close_connection = True
                    return
                if mode == "slow":
                    time.sleep(fake.delay)
                if mode == "http_500":
                    return self._send(500, b'{"error": {"message": "internal error"}}')
                content = fake.answer(body)
                if mode == "not_json":
                    text = "Sure! I think the robot should " + json.dumps(content)
                elif mode == "bad_schema":
                    text = json.dumps({"choice": content})
                elif mode == "inadmissible":
                    text = json.dumps({"decision": {"kind": "run_skill", "skill": _inadmissible(_schema_of(body))}})
                else:
                    text = json.dumps(content)
                words = len(_prompt_of(body).split())
                reply = {
                    "id": "fake",
                    "object": "chat.completion",
                    "model": body.get("model"),
                    "choices": [{"index": 0, "message": {"role": "assistant", "content": text}, "finish_reason": "stop"}],
                    "usage": {"prompt_tokens": words, "completion_tokens": len(text.split()), "total_tokens": words + len(text.split())},
                }
                self._send(200, json.dumps(reply).encode())

            def _send(self, status: int, data: bytes) -> None:
                try:
                    self.send_response(status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    self.end_headers()
                    self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):  # the client gave up waiting (a timeout test)
                    self.close_connection = True

        return Handler


class _QuietServer(ThreadingHTTPServer):
    """Request threads are joined on close (nothing writes after a test ends); a vanished client is no error."""

    daemon_threads = False
    block_on_close = True

    def handle_error(self, request: Any, client_address: Any) -> None:
        """Clients of a test double hang up on purpose."""


def _schema_of(body: dict[str, Any]) -> dict[str, Any]:
    fmt = body.get("response_format") or {}
    if "json_schema" in fmt:
        return fmt["json_schema"]["schema"]
    return (body.get("structured_outputs") or {}).get("json", {})


def _prompt_of(body: dict[str, Any]) -> str:
    content = body["messages"][-1]["content"]
    return content if isinstance(content, str) else "\n".join(p.get("text", "") for p in content if p.get("type") == "text")


def rule_choice(options: list[dict[str, Any]], prompt: str) -> dict[str, Any]:
    """The rule scheduler's choice, from the schema's options and Ψ's artifact lines."""
    fresh = {kind for kind, state in _ARTIFACT.findall(prompt) if state == "fresh"}
    by_kind = {o["properties"]["kind"]["enum"][0]: o for o in options}
    for option in options:
        if option["properties"]["kind"]["enum"][0] != "run_skill":
            continue
        match = _WRITES.search(option.get("description", ""))
        writes = [w.strip() for w in match.group(1).split(",")] if match else []
        if any(w not in fresh for w in writes):
            return {"kind": "run_skill", "skill": option["properties"]["skill"]["enum"][0]}
    if "advance" in by_kind:
        return {"kind": "advance"}
    return {"kind": "finish", "reason": "stuck: nothing admissible to do"}


def _inadmissible(schema: dict[str, Any]) -> str:
    offered = {o["properties"]["skill"]["enum"][0] for o in schema["properties"]["decision"]["anyOf"] if "skill" in o["properties"]}
    return next(s for s in ("execute_chunk", "recover", "build_plan") if s not in offered)
