"""Task YAMLs, their validation errors and the success predicates — no simulator needed."""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from engine.errors import ConfigError
from engine.types import Subgoal
from envs import predicates
from envs.task_spec import task_entities, validate_task
from envs.tasks import TASK_DIR, load_task, task_names
from envs.world import Body, Region, WorldState

TASKS = task_names()
ROOT = Path(__file__).resolve().parents[2]


def _raw(name: str) -> dict:
    return yaml.safe_load((TASK_DIR / f"{name}.yaml").read_text())


@pytest.mark.parametrize("name", TASKS)
def test_every_task_validates_and_names_only_known_things(name):
    spec = load_task(name)
    names = task_entities(spec)
    assert spec.name == name
    for subgoal in spec.subgoals:
        assert set(subgoal.args) <= set(names), subgoal.text


def test_suite_covers_the_required_kinds():
    specs = {n: load_task(n) for n in TASKS}
    assert {"reach_site", "lift_brick", "place_brick", "place_cradle", "lift_large_box", "stack_2_bricks"} <= set(specs)
    authored = [s for s in specs.values() if s.scene is not None]
    assert len(authored) >= 6
    assert sum(len(s.plan) >= 4 for s in specs.values()) >= 3
    assert sum(s.memory is not None for s in specs.values()) >= 2
    assert any(p.shape == "bin" for s in authored for p in s.scene.props.values())


def test_unknown_prop_in_success_names_the_key_path_and_following_the_hint_fixes_it():
    cfg = _raw("put_box_in_zone")
    broken = copy.deepcopy(cfg)
    broken["success"]["all"][0]["in_region"][0] = "red_bx"
    with pytest.raises(ConfigError) as info:
        validate_task(broken)
    line = info.value.one_line()
    assert line.startswith("task.success.all[0].in_region[0]: unknown prop 'red_bx'")
    assert "did you mean 'red_box'?" in line
    broken["success"]["all"][0]["in_region"][0] = "red_box"
    assert validate_task(broken).name == "put_box_in_zone"


@pytest.mark.parametrize(
    ("edit", "path"),
    [
        (lambda c: c["plan"].append("fly red_box"), "task.plan[6]"),
        (lambda c: c["plan"].append("carry red_box to grean_zone"), "task.plan[6]"),
        (lambda c: c.__setitem__("max_stepz", 3), "task.max_stepz"),
        (lambda c: c.__setitem__("builtin", "lift_brick"), "task"),
        (lambda c: c["scene"]["props"]["red_box"].__setitem__("shape", "cone"), "task.scene.props.red_box.shape"),
        (lambda c: c.__setitem__("success", {"inside": ["red_box", "green_zone"]}), "task.success"),
        (lambda c: c["scene"]["place"].pop("red_box"), "task.scene.place.red_box"),
    ],
)
def test_invalid_tasks_report_where(edit, path):
    cfg = _raw("put_box_in_zone")
    edit(cfg)
    with pytest.raises(ConfigError) as info:
        validate_task(cfg)
    assert info.value.path == path
    assert info.value.one_line().startswith(path + ":")


def test_return_needs_a_remembered_place():
    cfg = _raw("return_box")
    cfg["plan"].append("return box")
    assert validate_task(copy.deepcopy(cfg)).plan[-1] == "return box"
    cfg["memory"]["places"] = {}
    cfg["success"] = {"in_region": ["box", "zone"]}
    with pytest.raises(ConfigError, match="box_start"):
        validate_task(cfg)


def _world(box_pos, held=None, latched=frozenset()):
    box = Body(pos=np.array(box_pos, float), quat=np.array([1.0, 0, 0, 0]), half=np.full(3, 0.02), vel=np.zeros(3))
    base = Body(pos=np.array([0.1, 0.0, 0.02]), quat=np.array([1.0, 0, 0, 0]), half=np.full(3, 0.02), vel=np.zeros(3))
    start = Body(pos=np.array([0.0, 0.0, 0.02]), quat=np.array([1.0, 0, 0, 0]), half=np.full(3, 0.02), vel=np.zeros(3))
    zone = Region(center=np.array([0.0, 0.0, 0.03]), half=np.array([0.05, 0.05, 0.03]))
    return WorldState(
        step=0,
        episode=1,
        task="t",
        objects={"box": box, "base": base},
        regions={"zone": zone},
        pinch_pos=np.zeros(3),
        pinch_rmat=np.eye(3),
        arm_qpos=np.zeros(6),
        arm_qvel=np.zeros(6),
        finger_qpos=np.full(3, 0.15),
        finger_qvel=np.zeros(3),
        held=held,
        initial={"box": start},
        aliases={"cued": "zone"},
        latched=latched,
    )


NAMES = {"box": "prop", "base": "prop", "zone": "region", "cued": "alias"}


@pytest.mark.parametrize(
    ("tree", "where", "expected"),
    [
        ({"in_region": ["box", "zone"]}, [0.01, 0.0, 0.02], True),
        ({"in_region": ["box", "zone"]}, [0.2, 0.0, 0.02], False),
        ({"in_region": ["box", "cued"]}, [0.01, 0.0, 0.02], True),
        ({"on_top_of": ["box", "base"]}, [0.1, 0.005, 0.06], True),
        ({"on_top_of": ["box", "base"]}, [0.1, 0.005, 0.1], False),
        ({"not": {"in_region": ["box", "zone"]}}, [0.2, 0.0, 0.02], True),
        ({"any": [{"in_region": ["box", "zone"]}, {"on_top_of": ["box", "base"]}]}, [0.1, 0.0, 0.06], True),
        ({"all": [{"in_region": ["box", "zone"]}, {"held": "box"}]}, [0.0, 0.0, 0.02], False),
        ({"lifted": {"object": "box", "height": 0.05}}, [0.0, 0.0, 0.08], True),
        ({"near": {"object": "box", "to": "base", "within": 0.05}}, [0.07, 0.0, 0.02], True),
    ],
)
def test_predicates(tree, where, expected):
    tree = predicates.parse(tree, "task.success", NAMES)
    assert tree.evaluate(_world(where)) is expected


def test_visited_latches():
    tree = predicates.parse({"visited": ["box", "zone"]}, "task.success", NAMES)
    assert not tree.evaluate(_world([0.3, 0.0, 0.02]))
    assert tree.evaluate(_world([0.3, 0.0, 0.02], latched=frozenset({("visited", "box", "zone")})))


def test_plan_subgoals_parse_with_targets():
    spec = load_task("cued_zone")
    carry = next(s for s in spec.subgoals if s.verb == "carry")
    assert carry == Subgoal.parse("carry box to cued_zone")
    assert carry.target == "cued_zone"


def test_validation_and_light_modules_import_no_simulator():
    code = (
        "import sys; import envs, envs.task_spec, envs.tasks, policies, policies.oracle, policies.checks;"
        "envs.tasks.load_task('place_brick');"
        "bad = [m for m in ('mujoco', 'dm_control') if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)"
    )
    result = subprocess.run([sys.executable, "-c", code], check=False, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
