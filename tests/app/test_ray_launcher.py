"""A collection sweep through Hydra's Ray launcher on a local Ray instance, built into one dataset.

The same command runs on a Ray cluster with ``hydra.launcher.ray.init.address`` pointing at its head.
"""

from __future__ import annotations

import json
import subprocess
from collections.abc import Callable
from pathlib import Path

import pyarrow.parquet as pq


def test_collect_through_the_ray_launcher_then_build_the_dataset(
    esk_process: Callable[..., subprocess.CompletedProcess[str]], tmp_path: Path
) -> None:
    import ray  # noqa: F401 - part of the test extra: this test must run in CI, never skip

    sweep = tmp_path / "sweep"
    proc = esk_process(
        "collect",
        "-m",
        "task=lift_brick,put_box_in_zone",
        "seed=7",
        "run.episodes=1",
        "run.progress=false",
        "hydra/launcher=ray_cluster",
        "+hydra.launcher.ray.init.num_cpus=2",
        "+hydra.launcher.ray.init.include_dashboard=false",
        f"hydra.sweep.dir={sweep}",
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    summaries = sorted(sweep.rglob("summary.json"))
    assert sorted(json.loads(p.read_text())["task"] for p in summaries) == ["lift_brick", "put_box_in_zone"]
    assert all(json.loads(p.read_text())["complete"] for p in summaries)

    proc = esk_process("dataset", "build", str(sweep), f"out={tmp_path / 'ds'}", "progress=false")
    assert proc.returncode == 0, proc.stderr[-3000:]
    info = json.loads((tmp_path / "ds/meta/info.json").read_text())
    assert info["total_episodes"] == 2
    episodes = pq.read_table(tmp_path / "ds/meta/episodes/chunk-000/file-000.parquet").to_pydict()
    assert sorted(episodes["task_name"]) == ["lift_brick", "put_box_in_zone"]
