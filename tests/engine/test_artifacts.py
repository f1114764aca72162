"""Versions, provenance and automatic, transitive invalidation in the artifact store."""

from __future__ import annotations

from engine.runtime.artifacts import ArtifactDag, ArtifactStore
from engine.types import Observation
from tests.helpers import fresh


def store() -> ArtifactStore:
    dag = ArtifactDag(
        {
            "observation": [],
            "grounding": ["observation"],
            "world_state": ["grounding"],
            "plan": [],
            "subgoal": ["plan"],
            "action_chunk": ["subgoal", "observation"],
            "execution_report": ["action_chunk"],
        },
        volatile=["observation"],
    )
    return ArtifactStore(dag)


def test_versions_and_provenance() -> None:
    s = store()
    s.write("observation", Observation(0, {}), "capture", 0)
    s.write("observation", Observation(0, {}), "capture", 1)
    g = s.write("grounding", {"box": "prop"}, "ground", 2)
    assert s.version("observation") == 2
    assert g.provenance() == {"producer": "ground", "step": 2, "deps": {"observation": 2}}


def test_new_observation_invalidates_dependents_transitively_and_only_them() -> None:
    s = store()
    s.write("observation", Observation(0, {}), "capture", 0)
    s.write("grounding", {}, "ground", 1)
    s.write("world_state", {}, "update", 2)
    s.write("plan", ["approach box"], "plan", 3)
    s.write("subgoal", "approach box", "select", 4)
    assert s.fresh_kinds() == {"observation", "grounding", "world_state", "plan", "subgoal"}
    before = s.fresh_kinds()
    s.write("observation", Observation(0, {}), "capture", 5)
    assert {k for k in before if not s.is_fresh(k)} == {"grounding", "world_state"}
    assert s.is_fresh("plan") and s.is_fresh("subgoal")  # nothing they depend on changed


def test_missing_dependency_means_stale() -> None:
    s = store()
    s.write("subgoal", "x", "select", 0)  # computed without a plan
    assert not s.is_fresh("subgoal")


def test_volatile_goes_stale_after_action_by_stamp() -> None:
    s = store()
    s.write("observation", Observation(10, {}), "capture", 0)
    s.write("plan", [], "plan", 0)
    s.write("subgoal", "x", "select", 0)
    s.write("action_chunk", "chunk", "execute", 1)
    s.write("execution_report", "report", "execute", 1)
    s.world_changed(at=26)
    assert not s.is_fresh("observation")
    # what was computed from the old observation stays consistent with it until a new one arrives
    assert s.is_fresh("execution_report")
    s.write("observation", Observation(10, {}), "capture (stale reading)", 2)
    assert not s.is_fresh("observation"), "a reading captured before the last action is stale however new its version"
    s.write("observation", Observation(26, {}), "capture", 3)
    assert s.is_fresh("observation")
    assert not s.is_fresh("action_chunk") and not s.is_fresh("execution_report")


def test_discard_makes_dependents_stale() -> None:
    s = store()
    s.write("plan", [], "plan", 0)
    s.write("subgoal", "x", "select", 0)
    s.discard("plan")
    assert not s.has("plan") and s.has("subgoal") and not s.is_fresh("subgoal")


def test_cached_freshness_equals_freshness_derived_from_scratch() -> None:
    """Freshness is cached and only what a change can affect is forgotten: after every random write, discard,
    restore and world change, each kind's cached answer equals the one derived from provenance alone."""
    import random

    dag = ArtifactDag(
        {"obs": [], "grounding": ["obs"], "world": ["obs", "grounding"], "plan": [], "subgoal": ["plan"], "chunk": ["subgoal", "obs"]},
        volatile=["obs"],
    )
    rng = random.Random(0)
    store = ArtifactStore(dag)
    for step in range(3000):
        op = rng.random()
        kind = rng.choice(dag.kinds)
        fresh_dependents = [k for k in dag.dependents[kind] if store.is_fresh(k)]
        if op < 0.55:
            store.write(kind, {"step": step} if kind == "obs" and rng.random() < 0.5 else kind, "p", step)
        elif op < 0.7:
            store.discard(kind)
        elif op < 0.85:
            store.world_changed(step if rng.random() < 0.5 else None)
        elif store.get(kind) is not None:
            store.restore(store.get(kind))
        if op < 0.7:  # a write or a discard leaves every dependent stale (the runtime announces exactly these)
            assert not any(fresh(store, k) for k in fresh_dependents), (step, kind)
        for k in dag.kinds:
            assert store.is_fresh(k) == fresh(store, k), (step, k)
