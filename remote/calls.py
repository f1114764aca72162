"""The audit trail: every call a remote component makes is one record, emitted into the trace.

The loop binds a sink to each component that has ``bind_trace`` (a ``model_call`` event per record:
request summary, latency, token counts where reported, the raw reply, attempts, error code); a
component used outside a loop keeps its records in ``calls`` (benchmarks and tests read them there).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from typing import Any

#: Raw replies longer than this are cut in the trace (the cut is marked).
MAX_REPLY_CHARS = 4000


class Recorder:
    """Mixin: ``record(...)`` goes to the bound sink, or to the ``calls`` deque when nothing is bound."""

    model_name = ""

    def __init__(self) -> None:
        self._sink: Callable[[dict[str, Any]], None] | None = None
        self.calls: deque[dict[str, Any]] = deque(maxlen=256)

    def bind_trace(self, sink: Callable[[dict[str, Any]], None]) -> None:
        """Send every call record to ``sink`` (the loop's ``model_call`` events)."""
        self._sink = sink

    def record(
        self,
        request: dict[str, Any],
        *,
        reply: Any = None,
        seconds: float = 0.0,
        tokens: dict[str, int] | None = None,
        attempts: int = 1,
        error: str | None = None,
    ) -> None:
        """One call: what was asked (a summary), what came back (raw, cut), how long, which error code."""
        if isinstance(reply, str) and len(reply) > MAX_REPLY_CHARS:
            reply = reply[:MAX_REPLY_CHARS] + f"…[{len(reply) - MAX_REPLY_CHARS} more chars]"
        rec = {
            "model": self.model_name,
            "request": request,
            "reply": reply,
            "seconds": round(seconds, 6),
            "tokens": dict(tokens or {}),
            "attempts": attempts,
            "error": error,
        }
        self.calls.append(rec)
        if self._sink is not None:
            self._sink(rec)
