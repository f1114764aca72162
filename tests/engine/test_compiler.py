"""Every static check of the compiler, with its literal message, and the default loop's snapshot."""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path
from typing import Any

import pytest

from engine.app.config import validate_model
from engine.compile.compiler import compile_loop
from engine.errors import ConfigError
from engine.spec.loop import LoopSpec
from tests.helpers import compose

SNAPSHOT = Path(__file__).parent.parent / "snapshots" / "default_loop.json"


def mini() -> dict[str, Any]:
    """A two-phase loop small enough to break one thing at a time."""
    return {
        "artifacts": {"x": {}, "y": {"depends_on": ["x"]}},
        "skills": {
            "make_x": {"fn": "noop", "writes": ["x"]},
            "make_y": {"fn": "noop", "reads": ["x"], "writes": ["y"], "routes": ["done"]},
        },
        "phases": {"a": {"skills": ["make_x"], "exit": ["x"]}, "b": {"skills": ["make_y"], "exit": ["y"], "next": None}},
        "routes": {"done": {"to": "FINISH"}},
        "finish": {"from": ["b"]},
        "budgets": {"steps": 10},
    }


def build(data: dict[str, Any]):  # type: ignore[no-untyped-def]
    return compile_loop(validate_model(LoopSpec, data, "loop"), "loop")


def broken(change) -> dict[str, Any]:  # type: ignore[no-untyped-def]
    data = mini()
    change(data)
    return data


CASES = {
    "unknown skill fn": (
        lambda d: d["skills"]["make_x"].update(fn="noopp"),
        "loop.skills.make_x.fn: unknown skill 'noopp'; did you mean 'noop'?",
    ),
    "unknown predicate": (
        lambda d: d["skills"]["make_y"].update(requires=[{"readines_passed": {}}]),
        "loop.skills.make_y.requires[0].readines_passed: unknown predicate 'readines_passed'; did you mean 'readiness_passed'?",
    ),
    "bad predicate arguments": (
        lambda d: d["skills"]["make_y"].update(requires=[{"fresh": {"knd": "x"}}]),
        "loop.skills.make_y.requires[0].fresh: bad arguments {'knd': 'x'}",
    ),
    "unknown skill in a phase": (
        lambda d: d["phases"]["a"].update(skills=["make_xx"]),
        "loop.phases.a.skills[0]: unknown skill 'make_xx'; did you mean 'make_x'?",
    ),
    "read no skill can have produced on a path into the phase": (
        lambda d: _late_read(d),
        "loop.skills.make_x.reads[0]: skill 'make_x' in phase 'a' reads 'z', which no skill can have produced on some path into 'a' (it is written only in b)",
    ),
    "unknown value type": (
        lambda d: d["artifacts"]["x"].update(type="plann"),
        "loop.artifacts.x.type: unknown value type 'plann'; did you mean 'plan'?",
    ),
    "role naming an undeclared artifact": (
        lambda d: d.update(roles={"subgoal": "sub"}),
        "loop.roles.subgoal: unknown artifact kind 'sub'",
    ),
    "unknown artifact in reads": (
        lambda d: d["skills"]["make_y"].update(reads=["xx"]),
        "loop.skills.make_y.reads[0]: unknown artifact kind 'xx'; did you mean 'x'?",
    ),
    "read that no skill produces": (
        lambda d: (d["artifacts"].update(z={}), d["skills"]["make_y"].update(reads=["x", "z"])),
        "loop.skills.make_y.reads[1]: skill 'make_y' reads 'z', which no skill in the loop's phases writes; add a skill that writes 'z' to a phase, or drop the read",
    ),
    "exit evidence the phase cannot produce": (
        lambda d: d["phases"]["a"].update(exit=["y"]),
        "loop.phases.a.exit[0]: exit evidence 'y' cannot be produced in phase 'a': none of its skills ['make_x'] writes it",
    ),
    "route to an unknown phase": (
        lambda d: d["routes"]["done"].update(to="FINSH"),
        "loop.routes.done.to: unknown phase 'FINSH'; did you mean 'FINISH'?",
    ),
    "skill route that is not declared": (
        lambda d: d["skills"]["make_y"].update(routes=["done", "retry"]),
        "loop.skills.make_y.routes[1]: unknown route 'retry'",
    ),
    "failure routed to an undeclared route": (
        lambda d: d["skills"]["make_y"].update(failures={"boom": {"route": "recover"}}),
        "loop.skills.make_y.failures.boom.route: unknown route 'recover'",
    ),
    "unreachable phase": (
        lambda d: d["phases"].update(c={"skills": [], "next": None}),
        "loop.phases.c: phase 'c' is unreachable from 'a'",
    ),
    "finish unreachable": (
        lambda d: (d["finish"].update({"from": []}), d["skills"]["make_y"].update(routes=[])),
        "loop.finish: FinishRun is unreachable: no reachable phase accepts finish and no route goes to FINISH",
    ),
    "depends_on cycle": (
        lambda d: d["artifacts"]["x"].update(depends_on=["y"]),
        "loop.artifacts.x.depends_on: depends_on has a cycle: x -> y -> x",
    ),
    "loop path without a budget": (
        lambda d: d["phases"]["b"].update(next="a"),
        "loop.routes: the loop path a -> b -> a is bounded by no budget (unbounded transitions: advance)",
    ),
    "no steps budget": (
        lambda d: d.update(budgets={"chunks": 3}),
        "loop.budgets: no 'steps' budget; add budgets.steps",
    ),
    "unknown budget": (
        lambda d: d["routes"]["done"].update(budget="retries"),
        "loop.routes.done.budget: unknown budget 'retries'",
    ),
    "fallback without a budget": (
        lambda d: d["routes"]["done"].update(on_exhausted="done"),
        "loop.routes.done.on_exhausted: on_exhausted without a budget",
    ),
    "chunks stored in an undeclared artifact": (
        lambda d: d["skills"]["make_y"].update(chunk={"max_horizon": 8}),
        "loop.skills.make_y.chunk.artifact: chunks are stored as 'action_chunk', which the skill does not write",
    ),
    "payload default outside its range": (
        lambda d: d["skills"]["make_x"].update(payload={"n": {"type": "int", "default": 9, "max": 3}}),
        "loop.skills.make_x.payload.n.default: default 9 does not satisfy its own schema",
    ),
    "unknown key in a skill": (
        lambda d: d["skills"]["make_x"].update(write=["x"]),
        "loop.skills.make_x.write: unknown key; did you mean 'writes'?",
    ),
}


def test_mini_loop_compiles() -> None:
    c = build(mini())
    assert c.order == ("a", "b")
    assert {(e.trigger, e.source, e.dest) for e in c.edges} == {
        ("advance", "a", "b"),
        ("finish", "b", "FINISH"),
        ("route_done", "b", "FINISH"),
    }


@pytest.mark.parametrize("name", sorted(CASES))
def test_static_check(name: str) -> None:
    change, message = CASES[name]
    with pytest.raises(ConfigError) as err:
        build(broken(change))
    assert err.value.one_line().startswith(message), err.value.one_line()


def _late_read(d: dict[str, Any]) -> None:
    """make_x (phase a) reads z, which only make_z in the later phase b writes."""
    d["artifacts"]["z"] = {}
    d["skills"]["make_z"] = {"fn": "noop", "writes": ["z"]}
    d["skills"]["make_x"]["reads"] = ["z"]
    d["phases"]["b"]["skills"] = ["make_y", "make_z"]


def test_following_the_advice_fixes_the_error() -> None:
    data = broken(_late_read)
    with pytest.raises(ConfigError, match="move the read to loop.skills.make_x.optional"):
        build(data)
    data["skills"]["make_x"]["optional"] = data["skills"]["make_x"].pop("reads")
    build(data)


def default_loop() -> LoopSpec:
    return validate_model(LoopSpec, compose()["loop"], "loop")


def test_default_loop_snapshot() -> None:
    """The compiled default machine as sorted JSON: a YAML change shows up as a readable diff."""
    snap = json.dumps(compile_loop(default_loop()).snapshot(), indent=2, sort_keys=True) + "\n"
    if os.environ.get("UPDATE_SNAPSHOTS"):
        SNAPSHOT.write_text(snap)
    assert SNAPSHOT.exists(), (
        f"{SNAPSHOT} is missing: a snapshot test without its snapshot cannot fail; run with UPDATE_SNAPSHOTS=1 once and commit it"
    )
    assert snap == SNAPSHOT.read_text(), "compiled default loop changed: rerun with UPDATE_SNAPSHOTS=1 and review the diff"


def test_default_loop_shape() -> None:
    c = compile_loop(default_loop())
    assert c.order == ("observe", "plan", "preflight", "execute", "verify", "recover")
    assert set(c.skills["verify_progress"].routes) == {"advance", "continue", "reobserve", "replan", "recover", "finish"}
    assert c.dag.dependents["observation"] == ("action_chunk", "execution_report", "grounding", "readiness", "verification", "world_state")
    assert c.skills["execute_chunk"].max_horizon == 32


def test_spec_is_not_mutated_by_compile() -> None:
    data = copy.deepcopy(mini())
    build(data)
    assert data == mini()


PARAM_ERRORS = {
    "+loop.skills.recover.params.regrasp_form=lift": "loop.skills.recover.params.regrasp_form: unknown param of skill 'recover'; did you mean 'regrasp_from'?",
    "loop.skills.recover.params.strategies.object_dropped=regrab": "loop.skills.recover.params.strategies.object_dropped: Input should be 'retry', 'regrasp', 'replan', 'reobserve', 'skip' or 'abort' (got 'regrab')",
    "loop.skills.execute_chunk.params.conditioning=tsk": "loop.skills.execute_chunk.params.conditioning: Input should be 'subgoal' or 'task' (got 'tsk')",
    "+loop.skills.verify_progress.params.x=1": "loop.skills.verify_progress.params.x: skill 'verify_progress' takes no params; remove loop.skills.verify_progress.params",
}


@pytest.mark.parametrize("override", sorted(PARAM_ERRORS))
def test_skill_params_are_checked_against_the_skills_schema(override: str) -> None:
    """Before, ``params`` was a free dict: a typo passed `esk check` and misbehaved at run time."""
    with pytest.raises(ConfigError) as err:
        compile_loop(validate_model(LoopSpec, compose([override])["loop"], "loop"))
    assert err.value.one_line().startswith(PARAM_ERRORS[override])


def test_skill_params_come_validated_with_their_defaults() -> None:
    c = compile_loop(validate_model(LoopSpec, compose(["loop.skills.recover.params.regrasp_from=lift"])["loop"], "loop"))
    assert c.skills["recover"].params["regrasp_from"] == "lift"
    assert c.skills["execute_chunk"].params["horizon"] is None  # default filled in
