"""``esk serve actor=expert|learned [task=…] [serve.port=8000] [serve.host=127.0.0.1]``: one of our actors
behind the OpenPI websocket protocol, until SIGINT or SIGTERM.

The config is composed and validated like every verb's; the served actor is built from its registry with
the task's env (a scripted expert plans on the world state its clients send as ``esk/world``). The API
key comes from the environment variable ``serve.api_key_env`` names, so it never lands in a run dir.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
from typing import Any

import hydra
from omegaconf import DictConfig, OmegaConf
from pydantic import BaseModel, ConfigDict, Field, PositiveFloat

from engine import ConfigError, build_components, load_all, validate_config
from engine.app.cli import CONFIG
from engine.app.config import validate_model

#: Actors that are clients themselves: serving one would only forward requests.
CLIENT_ACTORS = ("openpi",)


class ServeSpec(BaseModel):
    """The ``serve`` section."""

    model_config = ConfigDict(extra="forbid")
    host: str = "127.0.0.1"
    port: int = Field(8000, ge=0, le=65535)
    api_key_env: str | None = Field(None, description="name of an environment variable holding the API key")
    max_frame_mb: PositiveFloat = 64


def build_server(resolved: dict[str, Any]) -> tuple[Any, ServeSpec, Any]:
    """The (not yet listening) server for a composed config, its settings, and the env to close."""
    from remote.server import PolicyServer, metadata_for

    resolved = dict(resolved)
    spec = validate_model(ServeSpec, resolved.get("serve") or {}, "serve")
    v = validate_config(resolved)
    if v.app.actor is None:
        raise ConfigError("actor", "esk serve needs an actor to serve", hint="add actor=expert (or another registered actor)")
    if v.app.actor.name in CLIENT_ACTORS:
        raise ConfigError(
            "actor.name",
            f"actor '{v.app.actor.name}' is a client of a policy server; serve one of ours",
            value=v.app.actor.name,
            hint="e.g. actor=expert",
        )
    key = None
    if spec.api_key_env:
        key = os.environ.get(spec.api_key_env)
        if not key:
            raise ConfigError(
                "serve.api_key_env",
                f"environment variable '{spec.api_key_env}' is not set",
                hint="export it, or set serve.api_key_env=null",
            )
    c = build_components(v)
    metadata = metadata_for(c.actor, c.env.action_spec, task=str(v.app.task.get("name", "")), actor_name=v.app.actor.name)
    horizon = int(getattr(c.actor, "horizon", 16))
    server = PolicyServer(
        c.actor, metadata, host=spec.host, port=spec.port, api_key=key, max_frame_bytes=int(spec.max_frame_mb * 2**20), horizon=horizon
    )
    return server, spec, c.env


@hydra.main(**CONFIG)
def serve_app(cfg: DictConfig) -> None:
    """``esk serve``."""
    load_all()
    logging.getLogger("websockets").setLevel(logging.WARNING)  # one line per connection is noise in a server log
    resolved = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(resolved, dict)  # a primary config is always a mapping
    server, spec, env = build_server(resolved)
    try:
        port = server.start()
    except OSError as e:
        env.close()
        raise ConfigError(
            "serve.port",
            f"cannot listen on {spec.host}:{spec.port} ({e.strerror or e})",
            hint="choose another serve.port (0: any free one)",
        ) from None
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    task = server.metadata.get("esk/task", "")
    print(
        f"esk serve: actor '{server.metadata.get('esk/actor')}' (task '{task}') on ws://{spec.host}:{port} — health: http://{spec.host}:{port}/healthz",
        flush=True,
    )
    try:
        while not stop.wait(0.5):
            pass
    finally:
        server.stop()
        env.close()
        print(f"esk serve: stopped after {server.served} request(s)", flush=True)
        sys.stdout.flush()
