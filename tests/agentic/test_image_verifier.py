"""The learned verifier with the camera image (``learner.image=front_close``): trains on traces collected with
``env.vision=true``, reads the request's image (no object poses, no world), loads back into the loop; clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from engine import ConfigError, InfraFailure
from learning.agentic.deploy import LearnedVerifier
from learning.agentic.samples import verifier_samples
from learning.agentic.train import train_verifier
from tests.agentic.conftest import TINY_VERIFIER, run_into

VISION = ["task=lift_brick", "env.vision=true", "env.prop_features=false"]


@pytest.fixture(scope="module")
def vision_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("vision")
    run_into(out, [*VISION, "run.episodes=2", "seed=0"])
    return out


def test_image_verifier_reads_the_image(vision_run: Path, tmp_path: Path, toy_runs: dict[str, Path]) -> None:
    m = train_verifier(
        {**TINY_VERIFIER, "image": "front_close", "channels": 8, "steps": 20, "batch_size": 16},
        [str(vision_run)],
        tmp_path,
        log=lambda _: None,
    )
    assert m["train_samples"] > 0
    ver = LearnedVerifier.load(tmp_path / "checkpoint")
    assert ver.needs_world is False and ver.config["image_shape"] == [84, 84, 3]
    s = verifier_samples(min((vision_run / "traces").glob("*.jsonl")))[0]
    assert not any(k.startswith(("brick", "duplo")) for k in s.observation)  # no object poses: the image is the object
    x, ids = ver.inputs(s.observation, s.subgoal, s.plan, s.subgoal_index, s.chunks_on_subgoal)
    img = ver.image(s.observation)
    assert img.shape == (1, 84, 84, 3) and img.dtype == np.uint8
    with torch.no_grad():
        a = ver.net(torch.from_numpy(x), torch.from_numpy(ids), torch.from_numpy(img))
        b = ver.net(torch.from_numpy(x), torch.from_numpy(ids), torch.from_numpy(255 - img))
    assert not torch.allclose(a, b)  # the logits depend on the pixels
    with pytest.raises(InfraFailure, match="front_close"):
        ver.image({k: v for k, v in s.observation.items() if k != "front_close"})
    with pytest.raises(ConfigError, match="learner.image"):
        train_verifier({**TINY_VERIFIER, "image": "front_close"}, [str(toy_runs["clean"])], tmp_path / "toy", log=lambda _: None)


def test_image_verifier_in_the_loop(vision_run: Path, tmp_path: Path) -> None:
    train_verifier(
        {**TINY_VERIFIER, "image": "front_close", "channels": 8, "steps": 5, "batch_size": 16},
        [str(vision_run)],
        tmp_path,
        log=lambda _: None,
    )
    s = run_into(
        tmp_path / "run",
        [*VISION, "verifier=learned", f"verifier.checkpoint={tmp_path / 'checkpoint'}", "seed=100000", "loop.budgets.steps=60"],
    )
    ep = s["episodes"][0]
    assert ep["env_steps"] > 0 and sum(ep["verdicts"].values()) > 0  # the learned verifier judged chunks
