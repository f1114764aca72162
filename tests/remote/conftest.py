"""Fixtures for the remote components: real servers on loopback (a policy server in a thread, a fake VLM)."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from tests.helpers import compose

TOY = ["task=toy_pick", "env=toy", "actor.horizon=8"]
#: fast failure settings for tests: short timeouts, one retry, tiny backoff
FAST = ["actor.timeout_s=0.3", "actor.connect_timeout_s=0.5", "actor.retries=1", "actor.backoff_s=0.01"]


ESK = [sys.executable, "-c", "from engine.app.cli import main; main()"]


class Served:
    """``esk serve …`` as a subprocess on a free port."""

    def __init__(self, *overrides: str) -> None:
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        self.proc = subprocess.Popen(
            [*ESK, "serve", *overrides, "serve.port=0", "hydra.run.dir=.", "hydra.output_subdir=null"],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
            cwd=os.getcwd(),
        )
        self.lines: list[str] = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            line = self.proc.stdout.readline()  # type: ignore[union-attr]
            if not line:
                break
            self.lines.append(line)
            match = re.search(r"on ws://127\.0\.0\.1:(\d+)", line)
            if match:
                self.port = int(match.group(1))
                return
        self.proc.kill()
        raise RuntimeError("esk serve did not start: " + "".join(self.lines))

    def stop(self, sig: int = signal.SIGTERM) -> tuple[int, str]:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        out, _ = self.proc.communicate(timeout=20)
        return self.proc.returncode, "".join(self.lines) + out


@contextlib.contextmanager
def toy_server(fault: str | None = None, **kwargs: Any) -> Iterator[Any]:
    """The toy world's expert behind our policy server (``fault``: a FaultyPolicyServer mode) on a free port."""
    from remote.serve import build_server
    from remote.testing import FaultyPolicyServer

    server, _, env = build_server(compose([*TOY, "serve.port=0"]))
    if fault is not None:
        server = FaultyPolicyServer(
            server.actor, server.metadata, fault, port=0, horizon=server.horizon, action_spec=server.action_spec, task=server.task, **kwargs
        )
    server.start()
    try:
        yield server
    finally:
        server.stop()
        env.close()


def run(overrides: list[str], out: Path, observers: tuple[Any, ...] = ()) -> dict[str, Any]:
    """``esk run`` in-process: compose, validate, run the episodes into ``out``; the summary."""
    from engine import run_episodes, validate_config

    resolved = compose(overrides)
    return run_episodes(validate_config(resolved), resolved, out, observers=list(observers))


def events(out: Path, episode: int = 0) -> list[Any]:
    """The typed events of one episode's trace."""
    from engine import read_trace

    return read_trace(out / "traces" / f"episode_{episode:04d}.jsonl").events


@pytest.fixture
def toy_actor() -> Iterator[Any]:
    """The toy env and its in-process expert."""
    from engine import ACTORS, ENVS, validate_config

    v = validate_config(compose(TOY))
    env = ENVS.get("toy")(v.params["env"], v.task)
    yield env, ACTORS.get("expert")(v.params["actor"], env)
    env.close()
