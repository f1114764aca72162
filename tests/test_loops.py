"""Every loop declared in conf/loop compiles and runs: the phase set is data, not code."""

from __future__ import annotations

from pathlib import Path

import pytest

from engine.app.runner import build_loop
from tests.helpers import TOY, validated

LOOPS = sorted(p.stem for p in (Path(__file__).resolve().parents[1] / "conf" / "loop").glob("*.yaml"))


def test_there_is_more_than_one_phase_set() -> None:
    assert {"default", "compact"} <= set(LOOPS)


@pytest.mark.parametrize("loop", LOOPS)
def test_loop_compiles_and_solves_the_toy_world(loop: str) -> None:
    v = validated(TOY + [f"loop={loop}"])
    assert v.compiled.spec.name == loop
    runner, _ = build_loop(v)
    result = runner.run_episode(0)
    assert result.success and result.reason == "finish" and result.stats["blocked"] == 0


@pytest.mark.parametrize("loop", LOOPS)
def test_loop_recovers_a_dropped_box_on_real_physics(loop: str) -> None:
    v = validated([f"loop={loop}", "task=put_box_in_zone", "faults=[{kind: drop_held, on_verb: carry}]"])
    runner, c = build_loop(v)
    try:
        result = runner.run_episode(0)
    finally:
        c.env.close()
    assert result.success and result.stats["faults"] == {"drop_held": 1} and result.stats["routes"]["regrasp"] == 1


def test_the_one_chunk_ablation_gives_every_subgoal_exactly_one_chunk() -> None:
    """Before, ``verifier.chunks: {}`` merged into the schedule's per-verb table and subgoals got 2–3 chunks."""
    from engine import build_loop

    v = validated([*TOY, "ablation=one_chunk"])
    assert v.params["verifier"].chunks is None and v.params["verifier"].default == 1
    loop, _ = build_loop(v)
    result = loop.run_episode(0)
    assert result.stats["chunks"] == result.subgoals_total - result.stats["routes"].get("skip", 0)
