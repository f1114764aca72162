"""Authoring checks (issue 11): every error of a task file at once, physical checks at `esk check` with
their key paths, task_invalid at reset, no_progress with evidence on a stuck episode, replay and fork."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from engine.errors import InfraFailure
from envs.tasks import TASK_DIR
from tests.helpers import esk

ESK = str(Path(sys.executable).with_name("esk"))


def esk_process(*args: str) -> tuple[int, str, str]:
    """``esk ARGS`` in a child process: an in-process ``esk run`` after MuJoCo was first imported under
    pytest's capture (as the world fixtures do) dies with "I/O operation on closed file"."""
    done = subprocess.run([ESK, *args], capture_output=True, text=True, timeout=300, check=False)
    return done.returncode, done.stdout, done.stderr


BASE = yaml.safe_load((TASK_DIR / "put_box_in_zone.yaml").read_text())


def _check_task(tmp_path: Path, edit) -> tuple[int, list[str]]:
    cfg = copy.deepcopy(BASE)
    cfg["name"] = "authored"
    edit(cfg)
    (tmp_path / "task").mkdir(exist_ok=True)
    (tmp_path / "task" / "authored.yaml").write_text(yaml.safe_dump(cfg))
    code, _, err = esk("check", "--config-dir", str(tmp_path), "task=authored")
    return code, [line for line in err.splitlines() if line]


def _set(path: str, value):
    def edit(cfg):
        node = cfg
        *parents, leaf = path.split(".")
        for key in parents:
            node = node[key]
        node[leaf] = value

    return edit


PHYSICAL = [  # (edit, the line it must print)
    (
        _set("scene.regions.green_zone.center", [0.1, -0.45, 0.03]),
        "esk: config error: task.scene.regions.green_zone.center: region 'green_zone' is out of the arm's reach: 0.86 m from its base at (0, 0.4), pinch height 0.12 m, reach 0.12..0.73 m; move it closer to the workspace centre (0, 0)",
    ),
    (
        _set("scene.place.red_box.x", [1.1, 1.3]),
        "esk: config error: task.scene.place.red_box.x: range [1.1, 1.3] leaves the table (|x| ≤ 1.0 m); keep start ranges within the arm's workspace, about ±0.2 m around the origin",
    ),
    (
        _set("scene.place.red_box.x", [0.15, -0.15]),
        "esk: config error: task.scene.place.red_box.x: range [0.15, -0.15] is reversed; write [-0.15, 0.15]",
    ),
    (
        _set("scene.props.red_box.size", [0.02, 0.02]),
        "esk: config error: task.scene.props.red_box.size: a box takes 3 sizes (half extents x, y, z), got 2; e.g. size: [0.02, 0.02, 0.02]",
    ),
    (
        _set("scene.props.red_box.size", [0.09, 0.09, 0.02]),
        "esk: config error: task.scene.props.red_box.size: 'red_box' is 0.180 m across its narrowest side; the open hand spans only 0.108 m; make it at most 0.054 half-width on one horizontal axis, or drop the grasping subgoals",
    ),
    (
        _set("success", {"near": {"object": "red_box", "to": "green_zone", "within": -1}}),
        "esk: config error: task.success.near.within: must be a finite number above zero; e.g. within: 0.05",
    ),
    (
        _set("scene.regions.green_zone.center", [float("nan"), 0.1, 0.03]),
        "esk: config error: task.scene.regions.green_zone.center[0]: Input should be a finite number; write a finite number (no nan, no inf)",
    ),
]


@pytest.mark.parametrize(
    ("edit", "line"),
    PHYSICAL,
    ids=["unreachable_zone", "off_table_range", "reversed_range", "bad_size", "too_wide_for_hand", "negative_tolerance", "nan"],
)
def test_each_physical_check_fails_at_check_with_its_key_path(tmp_path, edit, line):
    code, lines = _check_task(tmp_path, edit)
    assert code == 2 and lines == [line]


def test_following_the_hint_fixes_the_reversed_range(tmp_path):
    code, _ = _check_task(tmp_path, _set("scene.place.red_box.x", [-0.15, 0.15]))
    assert code == 0


def test_three_errors_in_one_file_print_three_lines(tmp_path):
    def edit(cfg):
        cfg["plan"].append("fly red_box")
        cfg["scene"]["place"]["red_box"]["x"] = [0.15, -0.15]
        cfg["success"] = {"near": {"object": "red_box", "to": "green_zne"}}

    code, lines = _check_task(tmp_path, edit)
    assert code == 2
    assert lines == [
        "esk: config error: task.plan[6]: unknown verb 'fly'; known: approach, carry, descend, grasp, lift, lower, place, press, reach, release, retreat, return, stack",
        "esk: config error: task.success.near.to: unknown name 'green_zne'; did you mean 'green_zone'? known: green_zone, red_box",
        "esk: config error: task.scene.place.red_box.x: range [0.15, -0.15] is reversed; write [-0.15, 0.15]",
    ]


def test_unknown_fault_param_fails_at_check_with_its_key_path():
    code, _, err = esk("check", "faults=[{kind: push, params: {objct: brick}}]")
    assert code == 2
    assert err.splitlines() == [
        "esk: config error: faults[0].params.object: required key is missing; 'push' takes: object, delta",
        "esk: config error: faults[0].params.objct: unknown fault param; did you mean 'object'? 'push' takes: object, delta",
    ]
    assert esk("check", "faults=[{kind: push, params: {object: brick}}]")[0] == 0


def test_a_sampled_placement_out_of_reach_is_task_invalid_at_reset():
    from envs.dm_env import ManipulationEnv
    from envs.task_spec import TaskSpec

    cfg = copy.deepcopy(BASE)
    cfg["scene"]["place"]["red_box"] = {"x": [0.0, 0.01], "y": [-0.55, -0.54]}  # 0.95 m from the base
    env = ManipulationEnv(TaskSpec.model_validate(cfg))  # the schema only: esk check would refuse it
    try:
        with pytest.raises(InfraFailure) as info:
            env.reset(0)
        assert info.value.code == "task_invalid" and "out of the arm's reach" in str(info.value)
        assert info.value.evidence["object"] == "red_box" and info.value.evidence["residual"] > 0.01
    finally:
        env.close()


def _hovering(env):
    """The scripted expert, except that it only ever holds the hand where it is (it never finishes an approach)."""
    from policies.behaviours import Motion
    from policies.expert import ScriptedExpert

    class Hovering(ScriptedExpert):
        def motion(self, world, subgoal):
            return Motion()

    return Hovering(env)


def test_no_progress_is_reported_with_distance_and_trend_on_a_stuck_episode(world_env):
    from engine.runtime.loop import AgentLoop
    from policies.components import make_oracle
    from policies.planners import TemplatePlanner
    from policies.schedulers import RuleScheduler
    from tests.helpers import validated

    env = world_env("put_box_in_zone")
    v = validated(["task=put_box_in_zone", "loop.budgets.recoveries=1", "loop.skills.recover.params.strategies.no_progress=abort"])
    loop = AgentLoop(
        v.compiled,
        env,
        RuleScheduler(v.compiled),
        actor=_hovering(env),
        verifier=make_oracle(v.params["verifier"], env),
        planner=TemplatePlanner(),
    )
    events: list = []

    class Collect:
        def on_event(self, ev):
            events.append(ev)

    result = loop.run_episode(0, observers=[Collect()])
    stuck = [e for e in events if e.type == "failure" and e.code == "no_progress"]
    assert stuck and not result.success
    evidence = stuck[0].evidence
    assert len(evidence["trend"]) == 5 and evidence["distance"] > 0.05
    assert evidence["best"] <= evidence["distance"] and max(evidence["trend"]) - min(evidence["trend"]) < 0.005
    assert stuck[0].message == "verifier: 'approach red_box' no_progress"
    assert (
        result.stats["chunks"] == 6
    )  # measured from chunk 2, found after patience=4 chunks without getting closer, not after max_chunks=12
    from engine.report.explain import in_words

    assert in_words("no_progress", evidence).startswith("the hand stopped getting closer: ")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("recorded")
    code, _, err = esk_process("run", "task=put_box_in_zone", "run.episodes=2", f"hydra.run.dir={out}")
    assert code == 0, err
    return out


def test_replay_is_bit_identical(recorded):
    from engine.app.replay import replay

    r = replay(recorded / "traces" / "episode_0001.jsonl", echo=lambda *a: None)  # the env had run episode 0 before
    assert r["identical"] and r["outcome_matches"] and r["success"]
    assert r["chunks"] >= 8 and r["states"] == r["chunks"] + 1
    code, out, err = esk_process("replay", str(recorded / "traces" / "episode_0000.jsonl"))
    assert code == 0, err
    assert "physics bit-identical at every chunk boundary; outcome success as recorded" in out


def test_replay_notices_a_changed_state(recorded, tmp_path):
    import shutil

    run = tmp_path / "run"
    shutil.copytree(recorded, run)
    rows = run / "traces" / "episode_0000.states"
    data = np.fromfile(rows, dtype="<f8")
    size = data.size // len((run / "traces" / "episode_0000.states.index").read_text().splitlines())
    data[3 * size + 5] += 1e-12  # the qpos of state 3, off by one part in 10^12
    data.tofile(rows)
    code, _, err = esk_process("replay", str(run / "traces" / "episode_0000.jsonl"))
    assert code == 1 and "physics differ after chunk 3" in err


def test_fork_from_mid_episode_continues_from_the_exact_state_and_succeeds(recorded, tmp_path):
    trace = recorded / "traces" / "episode_0001.jsonl"
    index = [json.loads(line) for line in (recorded / "traces" / "episode_0001.states.index").read_text().splitlines()]
    mid = index[len(index) // 2]["env_steps"]
    code, _, err = esk_process("run", f"fork={trace}@{mid}", "actor.horizon=8", "task=put_box_in_zone", f"hydra.run.dir={tmp_path}")
    assert code == 0, err
    row = json.loads((tmp_path / "summary.json").read_text())["episodes"][0]
    assert row["success"] and row["env_steps"] > mid
    forked = [json.loads(line) for line in (tmp_path / "traces" / "episode_0000.states.index").read_text().splitlines()]
    assert forked[0]["env_steps"] == mid
    start = np.fromfile(tmp_path / "traces" / "episode_0000.states", dtype="<f8")[: forked[0]["size"]]
    saved = np.fromfile(recorded / "traces" / "episode_0001.states", dtype="<f8")
    row_i = index[len(index) // 2]["row"]
    assert np.array_equal(start, saved[row_i * forked[0]["size"] : (row_i + 1) * forked[0]["size"]])
    code, out, err = esk_process("replay", str(tmp_path / "traces" / "episode_0000.jsonl"))  # the fork itself replays exactly
    assert code == 0 and "physics bit-identical at every chunk boundary" in out, err


def test_fork_at_a_step_without_a_saved_state_is_exit_2(recorded, tmp_path):
    code, _, err = esk_process("run", f"fork={recorded / 'traces' / 'episode_0000.jsonl'}@7", f"hydra.run.dir={tmp_path}")
    assert code == 2 and "fork: the trace saved no state at env step 7; chunk boundaries saved: 0, 16, 32" in err


def test_replay_takes_a_perturbation_from_the_recording(tmp_path):
    code, _, err = esk_process(
        "run", "task=put_box_in_zone", "faults=[{kind: drop_held, on_verb: carry, chunk_on_subgoal: 1}]", f"hydra.run.dir={tmp_path}"
    )
    assert code == 0, err
    code, out, err = esk_process("replay", str(tmp_path / "traces" / "episode_0000.jsonl"))
    assert code == 0, err
    assert "physics bit-identical at every chunk boundary, 1 perturbation(s) taken from the recording; outcome success as recorded" in out


def test_a_builtin_prop_too_wide_for_the_hand_is_flagged_at_check():
    code, out, _ = esk("check", "task=lift_large_box")
    assert code == 0
    assert (
        "note: task.builtin: 'box' of lift_large_box is 0.18 m across; the open hand spans 0.108 m, so a pinch grasp cannot succeed" in out
    )
    assert "note:" not in esk("check", "task=lift_brick")[1]
