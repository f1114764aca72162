"""VLM scheduler, planner and verifier against a real HTTP server on loopback that plays the model by
reading the schema it is sent (:class:`remote.testing.FakeVLM`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from engine import AdvanceStage, FinishRun, RunSkill, validate_config
from engine.runtime.events import ChunkExecuted, DecisionBlocked, DecisionMade, FailureRecorded, ModelCalled
from remote.schemas import decision_schema
from remote.testing import FakeVLM
from tests.helpers import compose
from tests.remote.conftest import TOY, events, run

FAST = ["scheduler.timeout_s=0.3", "scheduler.retries=1", "scheduler.backoff_s=0.01"]


def vlm(fake: FakeVLM, *slots: str) -> list[str]:
    return [o for slot in slots for o in (f"{slot}=vlm", f"{slot}.base_url={fake.base_url}")]


def decisions(out: Path, episode: int = 0) -> list[dict[str, Any]]:
    return [e.decision for e in events(out, episode) if isinstance(e, DecisionMade)]


def test_the_decision_schema_is_the_admissible_set_with_payload_schemas() -> None:
    resolved = compose(TOY)
    resolved["loop"]["skills"]["probe"] = {
        "fn": "noop",
        "payload": {"mode": {"type": "str", "choices": ["near", "far"], "default": "near"}},
    }
    resolved["loop"]["phases"]["observe"]["skills"].append("probe")
    compiled = validate_config(resolved).compiled
    schema = decision_schema(compiled, (RunSkill("probe"), AdvanceStage(), FinishRun()))
    options = schema["properties"]["decision"]["anyOf"]
    assert [o["properties"]["kind"]["enum"] for o in options] == [["run_skill"], ["advance"], ["finish"]]
    probe = options[0]["properties"]
    assert probe["skill"]["enum"] == ["probe"]
    payload = probe["payload"]
    mode = payload["properties"]["mode"]
    assert {"enum": ["near", "far"], "type": "string"} in mode["anyOf"]  # the contract's choices, as an enum
    assert all(o["additionalProperties"] is False for o in options)


def test_a_scripted_vlm_making_the_rule_choices_finishes_the_episode(tmp_path: Path) -> None:
    with FakeVLM() as fake:
        remote = run([*TOY, "run.episodes=2", *vlm(fake, "scheduler", "planner")], tmp_path / "vlm")
    local = run([*TOY, "run.episodes=2"], tmp_path / "rule")
    assert remote["successes"] == local["successes"] == 2 and remote["infra_failures"] == 0
    assert [decisions(tmp_path / "vlm", i) for i in (0, 1)] == [decisions(tmp_path / "rule", i) for i in (0, 1)]
    calls = [e for e in events(tmp_path / "vlm") if isinstance(e, ModelCalled)]
    assert {c.component for c in calls} == {"scheduler", "planner"}
    assert len([c for c in calls if c.component == "scheduler"]) == remote["episodes"][0]["decisions"]
    first = calls[0]
    assert first.tokens["prompt_tokens"] > 0 and first.reply.startswith('{"')
    assert "Admissible:" in next(c for c in calls if c.component == "scheduler").request["prompt"]


def test_on_the_real_simulator(tmp_path: Path) -> None:
    with FakeVLM() as fake:
        summary = run(["task=lift_brick", "seed=100000", *vlm(fake, "scheduler", "planner")], tmp_path)
    assert summary["successes"] == 1 and summary["infra_failures"] == 0


def test_camera_images_go_as_jpeg_data_urls() -> None:
    # (an in-process dm_control render here would break a later in-process `esk run` under pytest's capture)
    import base64
    import io

    from PIL import Image

    from remote.params import VLMPlannerParams
    from remote.vlm import VLMPlanner

    class Scene:
        plan_template = ("approach brick", "grasp brick")

        def entities(self) -> dict[str, str]:
            return {"brick": "prop"}

    image = np.zeros((84, 84, 3), np.uint8)
    image[:, :42] = (200, 30, 30)
    with FakeVLM() as fake:
        planner = VLMPlanner(VLMPlannerParams(base_url=fake.base_url), Scene())
        plan = planner.plan("lift the brick", Scene.plan_template, {"front_close": image, "joints": np.zeros(3)})
        parts = fake.requests[0]["messages"][-1]["content"]
    assert [s.text for s in plan] == list(Scene.plan_template)
    images = [p for p in parts if p["type"] == "image_url"]
    assert len(images) == 1 and images[0]["image_url"]["url"].startswith("data:image/jpeg;base64,")
    decoded = np.asarray(Image.open(io.BytesIO(base64.b64decode(images[0]["image_url"]["url"].split(",", 1)[1]))))
    assert decoded.shape == (84, 84, 3) and decoded[10, 10, 0] > 150 and decoded[10, 70, 0] < 50
    assert planner.calls[-1]["request"]["images"] == 1 and planner.calls[-1]["error"] is None


def test_vllm_structured_outputs_and_the_api_key(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("ESK_TEST_VLM_KEY", "sk-s3cret")
    with FakeVLM() as fake:
        summary = run(
            [*TOY, *vlm(fake, "scheduler"), "scheduler.structured=structured_outputs", "scheduler.api_key_env=ESK_TEST_VLM_KEY"], tmp_path
        )
        body, headers = fake.requests[0], fake.headers[0]
    assert summary["successes"] == 1
    assert "response_format" not in body and body["structured_outputs"]["json"]["required"] == ["decision"]
    assert headers["Authorization"] == "Bearer sk-s3cret"
    assert not any("sk-s3cret" in p.read_text() for p in tmp_path.rglob("*") if p.is_file() and p.suffix in (".jsonl", ".json", ".yaml"))


@pytest.mark.parametrize(
    ("mode", "blocked", "reply_error"),
    [
        ("not_json", "invalid_decision", "vlm_not_json"),
        ("bad_schema", "invalid_decision", "vlm_bad_schema"),
        ("inadmissible", "not_admissible", "vlm_inadmissible"),
    ],
)
def test_unusable_replies_are_blocked_decisions_then_an_infra_failure(mode: str, blocked: str, reply_error: str, tmp_path: Path) -> None:
    with FakeVLM(mode=mode) as fake:
        summary = run([*TOY, "run.episodes=2", *vlm(fake, "scheduler"), *FAST], tmp_path)
    for i, row in enumerate(summary["episodes"]):
        assert row["blocked_by_code"] == {blocked: 2} and row["chunks"] == 0 and row["reason"] == "infra"  # the third ends it
        assert row["infra_by_code"] == {"vlm_bad_replies": 1}
        evs = events(tmp_path, i)
        assert [e.error for e in evs if isinstance(e, ModelCalled)] == [reply_error] * 3
        if blocked == "invalid_decision":
            assert all(f"RejectedReply(code='{reply_error}'" in e.detail for e in evs if isinstance(e, DecisionBlocked))


@pytest.mark.parametrize(("mode", "code"), [("http_500", "vlm_http_error"), ("slow", "vlm_timeout"), ("drop", "vlm_unreachable")])
def test_a_broken_endpoint_mid_episode_ends_it_as_infra_and_the_next_runs(mode: str, code: str, tmp_path: Path) -> None:
    with FakeVLM(script=["ok"] * 25, mode=mode, delay=0.6) as fake:  # 25 good decisions (a few chunks), then broken
        summary = run([*TOY, "run.episodes=2", *vlm(fake, "scheduler"), *FAST], tmp_path)
    first, second = summary["episodes"]
    assert first["chunks"] > 0 and first["reason"] == second["reason"] == "infra"
    assert first["infra_by_code"] == second["infra_by_code"] == {code: 1} and second["chunks"] == 0
    evs = events(tmp_path)
    failure = next(e for e in evs if isinstance(e, FailureRecorded))
    assert failure.source == "scheduler" and failure.infra and not any(isinstance(e, ChunkExecuted) for e in evs[evs.index(failure) :])
    last = [e for e in evs if isinstance(e, ModelCalled)][-1]
    assert last.error == code and last.attempts == 2  # one retry, then give up


def test_planner_bad_replies_are_an_infra_failure_and_the_episode_aborts(tmp_path: Path) -> None:
    with FakeVLM(mode="not_json") as fake:
        summary = run([*TOY, *vlm(fake, "planner")], tmp_path)
    row = summary["episodes"][0]
    assert row["infra_by_code"] == {"planner_unavailable": 1} and row["chunks"] == 0 and row["reason"] == "abort"
    failure = next(e for e in events(tmp_path) if isinstance(e, FailureRecorded))
    assert failure.evidence["cause"] == "vlm_not_json"


def test_verifier_verdicts_drive_the_routes(tmp_path: Path) -> None:
    verdicts = [{"route": "continue", "done": False, "failure": None}, {"route": "recover", "done": False, "failure": "no_progress"}]
    with FakeVLM(verdicts=verdicts) as fake:
        summary = run([*TOY, *vlm(fake, "verifier")], tmp_path)
    row = summary["episodes"][0]
    assert row["verdicts"]["continue"] == 1 and row["verdicts"]["recover"] == 1 and row["verdicts"]["advance"] >= 1
    assert row["failures_by_code"].get("no_progress") == 1
    assert any(isinstance(e, ModelCalled) and e.component == "verifier" for e in events(tmp_path))
