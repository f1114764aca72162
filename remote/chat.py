"""A small client for an OpenAI-compatible chat endpoint (vLLM, …): JSON over HTTP, structured output.

``complete`` posts one ``/chat/completions`` request with the JSON schema the reply must follow (as
``response_format`` json_schema, or vLLM's ``structured_outputs``), retries timeouts, refused connections,
HTTP 429 and 5xx a bounded number of times with exponential backoff, and raises :class:`ChatError` with
a code (``vlm_timeout``, ``vlm_unreachable``, ``vlm_http_error``, ``vlm_bad_reply``) when it cannot.
"""

from __future__ import annotations

import base64
import http.client
import io
import json
import time
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import urlsplit

import numpy as np

from remote.params import Structured, VLMParams


class ChatError(Exception):
    """A chat request that failed, by code; ``transient`` ones are retried."""

    def __init__(self, code: str, message: str, transient: bool = False, body: str = "") -> None:
        super().__init__(message)
        self.code, self.transient, self.body = code, transient, body


@dataclass
class ChatReply:
    """The assistant's text, token counts, latency and attempts."""

    text: str
    tokens: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0
    attempts: int = 1
    retried: list[str] = field(default_factory=list)


def image_url(image: np.ndarray) -> dict[str, Any]:
    """A camera image as an OpenAI ``image_url`` content part (JPEG data URL)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.asarray(image, dtype=np.uint8)).save(buf, format="JPEG", quality=90)
    return {"type": "image_url", "image_url": {"url": "data:image/jpeg;base64," + base64.b64encode(buf.getvalue()).decode()}}


class ChatClient:
    """POSTs chat completions to ``params.base_url``."""

    def __init__(self, params: VLMParams) -> None:
        self.params = params
        url = urlsplit(params.base_url)
        if url.scheme not in ("http", "https") or not url.hostname:
            raise ValueError(f"base_url must be an http(s) URL, got {params.base_url!r}")
        self._https = url.scheme == "https"
        self._host, self._port = url.hostname, url.port or (443 if self._https else 80)
        self._path = url.path.rstrip("/") + "/chat/completions"

    def body(self, messages: list[dict[str, Any]], schema: dict[str, Any], name: str) -> dict[str, Any]:
        """The request body: model, messages, sampling and the schema in the configured form."""
        p = self.params
        body: dict[str, Any] = {"model": p.model, "messages": messages, "max_tokens": p.max_tokens, "temperature": p.temperature}
        if p.structured is Structured.response_format:
            body["response_format"] = {"type": "json_schema", "json_schema": {"name": name, "schema": schema, "strict": True}}
        elif p.structured is Structured.structured_outputs:
            body["structured_outputs"] = {"json": schema}
        return body

    def complete(self, messages: list[dict[str, Any]], schema: dict[str, Any], name: str) -> ChatReply:
        """One chat completion (with bounded retries); raise :class:`ChatError` when it cannot get one."""
        payload = json.dumps(self.body(messages, schema, name)).encode()
        p, retried, t0 = self.params, [], time.perf_counter()
        for attempt in range(p.retries + 1):
            if attempt:
                time.sleep(p.backoff_s * 2 ** (attempt - 1))
            try:
                data = self._post(payload)
                text, tokens = _content(data)
                return ChatReply(text, tokens, time.perf_counter() - t0, attempt + 1, retried)
            except ChatError as e:
                retried.append(e.code)
                if not e.transient or attempt == p.retries:
                    e.attempts = attempt + 1  # type: ignore[attr-defined]
                    raise
        raise AssertionError("unreachable")

    def _post(self, payload: bytes) -> Any:
        p = self.params
        cls = http.client.HTTPSConnection if self._https else http.client.HTTPConnection
        conn = cls(self._host, self._port, timeout=p.timeout_s)
        headers = {"Content-Type": "application/json"}
        key = p.key()
        if key:
            headers["Authorization"] = f"Bearer {key}"
        try:
            conn.request("POST", self._path, body=payload, headers=headers)
            response = conn.getresponse()
            raw = response.read(int(p.max_reply_mb * 2**20) + 1)
        except TimeoutError:
            raise ChatError("vlm_timeout", f"no reply within {p.timeout_s} s", True) from None
        except (ConnectionError, http.client.HTTPException, OSError) as e:
            raise ChatError("vlm_unreachable", f"{type(e).__name__}: {e}", True) from None
        finally:
            conn.close()
        text = raw.decode("utf-8", "replace")
        if len(raw) > p.max_reply_mb * 2**20:
            raise ChatError("vlm_bad_reply", f"reply body larger than {p.max_reply_mb} MB")
        if response.status != 200:
            transient = response.status == 429 or response.status >= 500
            raise ChatError("vlm_http_error", f"HTTP {response.status}: {text[:300]}", transient, text)
        try:
            return json.loads(text)
        except json.JSONDecodeError:
            raise ChatError("vlm_bad_reply", f"the response body is not JSON: {text[:200]!r}", False, text) from None


def _content(data: Any) -> tuple[str, dict[str, int]]:
    """The first choice's message text and the usage counts."""
    try:
        text = data["choices"][0]["message"]["content"]
    except (KeyError, IndexError, TypeError):
        raise ChatError("vlm_bad_reply", f"not a chat completion: {json.dumps(data)[:200]}", False, json.dumps(data)) from None
    if not isinstance(text, str):
        raise ChatError("vlm_bad_reply", "the message has no text content", False, json.dumps(data))
    usage = data.get("usage") if isinstance(data, dict) else None
    tokens = {
        k: int(v) for k, v in (usage or {}).items() if k in ("prompt_tokens", "completion_tokens", "total_tokens") and isinstance(v, int)
    }
    return text, tokens
