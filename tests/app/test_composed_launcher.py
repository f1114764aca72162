"""esk's joblib launcher (``hydra/launcher=local``): each job runs with the config the main process composed and checked."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]
ESK = str(Path(sys.executable).parent / "esk")
#: A Hydra callback (imported in each worker as its job arrives): how many configs has this process composed?
PROBE = """
import os
from hydra._internal.config_loader_impl import ConfigLoaderImpl

composed = 0
load = ConfigLoaderImpl.load_configuration


def counted(self, *args, **kwargs):
    global composed
    composed += 1
    return load(self, *args, **kwargs)


ConfigLoaderImpl.load_configuration = counted


class Probe:
    def on_job_start(self, config, **kwargs):
        with open({out!r}, "a") as f:
            f.write(f"{{os.getpid()}} {{composed}}\\n")
"""


def sweep(tmp_path: Path, launcher: str) -> list[tuple[int, int]]:
    """Run a toy sweep of two points on two workers with the probe; (pid, configs its process composed) per job."""
    out = tmp_path / "probe.txt"
    (tmp_path / "mods").mkdir()
    (tmp_path / "mods" / "esk_probe.py").write_text(PROBE.format(out=str(out)))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path / "mods"), os.environ.get("PYTHONPATH", "")])}
    args = [
        "+experiment=toy",
        "seed=0,1",
        f"hydra/launcher={launcher}",
        "hydra.launcher.n_jobs=2",
        "+hydra.callbacks.probe._target_=esk_probe.Probe",
    ]
    proc = subprocess.run(
        [ESK, "run", "-m", *args, f"hydra.sweep.dir={tmp_path / 'sweep'}"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        stdin=subprocess.DEVNULL,
        timeout=300,
        env=env,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    return [(int(pid), int(n)) for pid, n in (line.split() for line in out.read_text().splitlines())]


def test_jobs_run_with_the_config_composed_in_the_main_process(tmp_path: Path) -> None:
    """A worker composes nothing (it runs what the main process composed and the guard checked), and the jobs
    are numbered and placed as Hydra's launcher places them."""
    jobs = sweep(tmp_path, "local")
    assert len(jobs) == 2 and all(composed == 0 for _, composed in jobs), jobs
    numbered = {}
    for path in (tmp_path / "sweep").glob("*/.hydra/hydra.yaml"):
        job = yaml.safe_load(path.read_text())["hydra"]["job"]
        numbered[job["num"]] = (job["override_dirname"], (path.parents[1] / "summary.json").is_file())
    assert sorted(numbered) == [0, 1] and all(done for _, done in numbered.values())
    assert "seed=0" in numbered[0][0] and "seed=1" in numbered[1][0]


def test_hydras_own_joblib_launcher_composes_in_the_worker(tmp_path: Path) -> None:
    """The control: with Hydra's launcher (``hydra/launcher=joblib``) each worker composes its job's config."""
    jobs = sweep(tmp_path, "joblib")
    assert len(jobs) == 2 and all(composed >= 1 for _, composed in jobs), jobs
