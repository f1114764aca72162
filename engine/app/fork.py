"""``esk run fork=TRACE@STEP``: start every episode from the physics state a trace saved at env step STEP.

:class:`ForkedEnv` wraps the env adapter (Gymnasium-wrapper style, the wrapped one is ``.inner``): its
``reset`` resets the inner env with the *trace's* seed (so everything sampled at reset — placements, cue —
is the same), then restores the saved state. The loop itself starts fresh: it observes the restored world,
plans and goes on with whatever config this run has (another actor, vision on, recovery off). The env
must offer ``saved_states(trace)`` and ``restore(state)`` (the dm_control adapter does).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from engine.errors import ConfigError


def parse_fork(value: str) -> tuple[Path, int]:
    """``TRACE@STEP`` → (trace path, env step); a bad value is a :class:`ConfigError` at ``fork``."""
    path, sep, step = str(value).rpartition("@")
    if not sep or not step.strip().isdigit():
        raise ConfigError(
            "fork",
            "expected TRACE@STEP (a trace file and the env step of a chunk boundary)",
            value=value,
            hint="e.g. fork=outputs/…/traces/episode_0000.jsonl@64",
        )
    trace = Path(path)
    if not trace.is_file():
        raise ConfigError("fork", f"no trace file '{trace}'", value=value, hint="give the path of an episode_NNNN.jsonl of an earlier run")
    return trace, int(step)


class ForkedEnv:
    """An env whose every episode starts from one saved state of an earlier trace."""

    def __init__(self, inner: Any, fork: str) -> None:
        from engine.record.trace import read_trace

        self.inner = inner
        self.trace, self.env_step = parse_fork(fork)
        self.seed = int(read_trace(self.trace).header.seed)
        if not hasattr(inner, "saved_states"):
            raise ConfigError("fork", f"env '{type(inner).__name__}' cannot restore saved states", value=fork)
        try:
            states = inner.saved_states(self.trace)
        except FileNotFoundError as e:
            raise ConfigError("fork", str(e), value=fork) from None
        by_step = {meta["env_steps"]: state for meta, state in states}
        if self.env_step not in by_step:
            steps = ", ".join(str(s) for s in sorted(by_step))
            raise ConfigError(
                "fork", f"the trace saved no state at env step {self.env_step}", value=fork, hint=f"chunk boundaries saved: {steps}"
            )
        self.saved = by_step[self.env_step]

    def reset(self, seed: int) -> None:
        """Reset with the trace's seed and restore the saved state (``seed`` is ignored)."""
        del seed
        self.inner.reset(self.seed)
        self.inner.restore(self.saved)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)
