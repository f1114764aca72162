"""``esk serve actor=learned``: a learned actor behind the OpenPI protocol ends episodes as it does in-process.

Runs once the ``learning`` package (the learned actor) is installed; its fixtures train a tiny checkpoint.
"""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("learning.actor", reason="the learned actor (package learning/) is not on this branch yet")

from tests.learning.conftest import collected, dataset, trained  # noqa: F401 - session fixtures: a tiny checkpoint
from tests.remote.conftest import Served, run


def test_esk_serve_actor_learned_ends_episodes_as_in_process(
    trained: Path,  # noqa: F811 - the imported fixture
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    checkpoint = f"actor.checkpoint={trained / 'checkpoint'}"
    base = ["task=lift_brick", "seed=100000", "run.episodes=2", "loop.budgets.steps=120"]
    monkeypatch.chdir(tmp_path)
    server = Served("actor=learned", checkpoint, "task=lift_brick")
    try:
        remote = run([*base, "actor=openpi", f"actor.port={server.port}"], tmp_path / "remote")
        local = run([*base, "actor=learned", checkpoint], tmp_path / "local")
    finally:
        code, out = server.stop()
    rows = [[(e["success"], e["env_steps"], e["chunks"]) for e in s["episodes"]] for s in (remote, local)]
    assert rows[0] == rows[1] and remote["infra_failures"] == 0 and sum(e["chunks"] for e in remote["episodes"]) > 0
    assert code == 0, out
