"""The oracle's tolerances are config (``verifier.tolerances``): defaults unchanged, validated, and they decide verdicts."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from engine.types import Subgoal, VerifyRequest
from policies import checks
from policies.tolerances import DEFAULT, Tolerances
from tests.helpers import esk, validated


def test_the_config_defaults_are_the_experts_tolerances() -> None:
    from policies.components import ToleranceParams

    assert Tolerances(**ToleranceParams().model_dump()) == DEFAULT
    assert Tolerances(**validated([]).params["verifier"].tolerances.model_dump()) == DEFAULT
    assert (checks.XY_TOL, checks.FINE_XY, checks.Z_TOL, checks.YAW_TOL) == (0.012, 0.008, 0.015, 0.15)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("verifier.tolerances.xy=-0.01", "esk: config error: verifier.tolerances.xy: Input should be greater than 0 (got -0.01)"),
        ("verifier.tolerances.fine_z=abc", "esk: config error: verifier.tolerances.fine_z: Input should be a valid number"),
        ("verifier.tolerances.xyy=0.02", "esk: config error: verifier.tolerances.xyy: unknown key; did you mean 'xy'?"),
    ],
)
def test_a_bad_tolerance_is_one_line_naming_its_key_path(override: str, message: str) -> None:
    code, _, err = esk("check", override)
    assert code == 2 and err.strip().startswith(message) and len(err.strip().splitlines()) == 1, err
    fixed = override.split("=")[0].replace("xyy", "xy") + "=0.02"
    assert esk("check", fixed)[0] == 0  # following the advice makes the error go away


def test_a_wider_tolerance_accepts_the_hover_a_default_oracle_rejects(world_env) -> None:
    from policies.components import make_oracle
    from policies.grasping import grasp_pose

    env = world_env("lift_brick")
    env.reset(3)
    world = env.world()
    pose = grasp_pose(world, "brick")
    off = dataclasses.replace(
        world,
        pinch_pos=np.asarray(pose.hover) + [0.015, 0.0, 0.0],  # 15 mm off the hover pose: the expert's tolerance is 12
        pinch_rmat=np.asarray(pose.rot),
        finger_qpos=np.zeros_like(world.finger_qpos),
    )
    plan = (Subgoal.parse("approach brick"), Subgoal.parse("grasp brick"))
    request = VerifyRequest("lift the brick", plan[0], {}, 1, plan=plan, subgoal_index=0, world=off)
    default = make_oracle(validated(["task=lift_brick"]).params["verifier"], env)
    wide = make_oracle(validated(["task=lift_brick", "verifier.tolerances.xy=0.02"]).params["verifier"], env)
    assert wide.params.tol.xy == 0.02 and default.params.tol == DEFAULT
    assert default.verify(request).route != "advance"
    assert wide.verify(request).route == "advance"
