"""Reports of real episodes: the HTML viewer in headless Chromium, and the graph overlay from traces."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from tests.helpers import esk

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
DROP = "faults=[{kind: drop_held, on_verb: carry, chunk_on_subgoal: 1}]"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One vision episode of put_box_in_zone whose box is knocked out of the hand while it is carried."""
    out = tmp_path_factory.mktemp("vision_run")
    code, _, err = esk("run", "task=put_box_in_zone", "env.vision=true", DROP, f"hydra.run.dir={out}")
    assert code == 0, err
    return out


def test_the_dropped_box_is_regrasped(run_dir: Path) -> None:
    row = json.loads((run_dir / "summary.json").read_text())["episodes"][0]
    assert row["faults"] == {"drop_held": 1} and row["failures_by_code"].get("object_dropped") == 1
    assert row["routes"].get("regrasp") == 1 and row["success"]


@pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium is not installed (.ci/run installs it)")
def test_episode_page_loads_in_headless_chromium_with_frames_and_timeline(run_dir: Path, tmp_path: Path) -> None:
    code, _, err = esk("report", str(run_dir), f"report.out={tmp_path}")
    assert code == 0, err
    page = tmp_path / "episodes" / "traces_episode_0000.html"
    flags = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={tmp_path / 'profile'}",
    ]
    dom = subprocess.run([CHROMIUM, *flags, "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120, check=True).stdout
    assert dom.count('class="frame"') >= 8 and dom.count("data:image/png;base64,") >= 8  # camera frames, rendered by the page's script
    assert dom.count('class="seg ') >= 10 and 'class="seg recover"' in dom  # the phase timeline, recovery included
    assert "recovery regrasp for object_dropped" in dom and "success (finish)" in dom
    shot = tmp_path / "page.png"
    subprocess.run(
        [CHROMIUM, *flags, f"--screenshot={shot}", "--window-size=1100,900", page.as_uri()], capture_output=True, timeout=120, check=True
    )
    assert shot.read_bytes()[:4] == b"\x89PNG"


def test_graph_overlay_counts_come_from_the_traces(run_dir: Path) -> None:
    code, out, err = esk("graph", "graph.format=json", f"graph.overlay={run_dir}")
    assert code == 0, err
    overlay = json.loads(out)["overlay"]
    row = json.loads((run_dir / "summary.json").read_text())["episodes"][0]
    assert overlay["episodes"] == 1
    assert sum(overlay["decisions"].values()) == row["decisions"]
    assert overlay["transitions"]["recover>route_regrasp>preflight"] == 1
    assert overlay["transitions"]["verify>route_recover>recover"] == 1
