"""Wrappers around components (Gymnasium-wrapper style): each keeps the wrapped object as ``.inner`` and
forwards what it does not override, so cross-cutting concerns (timing, fault injection) stay out of the loop.
"""

from __future__ import annotations

import time
from collections import Counter
from typing import Any


class Wrapper:
    """Forwards every attribute it does not define to ``inner``."""

    def __init__(self, inner: Any) -> None:
        self.inner = inner

    def __getattr__(self, name: str) -> Any:
        if name == "inner":  # not set yet (copy, unpickle): never recurse
            raise AttributeError(name)
        return getattr(self.inner, name)

    @property
    def unwrapped(self) -> Any:
        """The innermost object."""
        inner = self.inner
        return inner.unwrapped if isinstance(inner, Wrapper) else inner


class Timed(Wrapper):
    """Adds the wall time of every method call of ``inner`` to ``timers[key]``."""

    def __init__(self, inner: Any, timers: Counter[str], key: str) -> None:
        super().__init__(inner)
        self.timers, self.key = timers, key

    def __getattr__(self, name: str) -> Any:
        attr = super().__getattr__(name)
        if not callable(attr):
            return attr
        timers, key = self.timers, self.key

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return attr(*args, **kwargs)
            finally:
                timers[key] += time.perf_counter() - t0

        return timed


class TimedEnv(Timed):
    """:class:`Timed` for the env, with ``step`` and ``steps`` direct (they are on the hot path)."""

    @property
    def steps(self) -> int:
        """Control steps since reset."""
        return self.inner.steps

    def step(self, action: Any) -> None:
        """Step the inner env, timed."""
        t0 = time.perf_counter()
        try:
            self.inner.step(action)
        finally:
            self.timers[self.key] += time.perf_counter() - t0
