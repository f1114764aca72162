"""The timing wrappers the runner puts around the components: they forward, time each call, and keep no stale value."""

from __future__ import annotations

from collections import Counter

from engine.runtime.wrappers import Timed, TimedEnv


class Inner:
    def __init__(self) -> None:
        self.steps = 0
        self.calls = 0

    def step(self, action: int) -> None:
        self.steps += action

    def act(self, x: int) -> int:
        self.calls += 1
        return 2 * x


def test_timed_forwards_times_every_call_and_reads_plain_attributes_afresh() -> None:
    timers: Counter[str] = Counter()
    inner = Inner()
    timed = Timed(inner, timers, "actor")
    assert timed.act(3) == 6 and timed.act(4) == 8 and inner.calls == 2
    assert timers["actor"] > 0
    inner.steps = 7
    assert timed.steps == 7  # a plain attribute is never cached
    assert timed.unwrapped is inner and Timed(timed, timers, "x").unwrapped is inner


def test_timed_env_steps_directly_and_counts_env_time() -> None:
    timers: Counter[str] = Counter()
    env = TimedEnv(Inner(), timers, "env")
    env.step(2)
    env.step(3)
    assert env.steps == 5 and timers["env"] > 0
