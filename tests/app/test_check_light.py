"""``esk check`` composes the config once and stays light (no numpy, MuJoCo or torch); INFO lines go to the log."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_check_composes_the_config_once(esk, monkeypatch: pytest.MonkeyPatch) -> None:
    from hydra._internal.config_loader_impl import ConfigLoaderImpl

    calls = []
    load = ConfigLoaderImpl.load_configuration
    monkeypatch.setattr(ConfigLoaderImpl, "load_configuration", lambda self, *a, **k: calls.append(1) or load(self, *a, **k))
    code, _, err = esk("check")
    assert code == 0, err
    assert len(calls) == 1


def test_a_sweep_still_composes_per_point(esk, tmp_path: Path) -> None:
    """The single composition is only for plain runs: a sweep over seeds gives each point its own config."""
    code, _, err = esk("run", "-m", "+experiment=toy", "seed=3,4", "hydra/launcher=basic", f"hydra.sweep.dir={tmp_path}")
    assert code == 0, err
    import json

    assert sorted(json.loads(p.read_text())["seed"] for p in tmp_path.rglob("summary.json")) == [3, 4]


PROBE = """
import sys
from engine.app.cli import main
try:
    main(["check"])
except SystemExit as e:
    assert not e.code, e.code
print(sorted(m for m in ("numpy", "torch", "mujoco", "dm_control") if m in sys.modules))
"""


def test_check_imports_no_simulator_or_torch() -> None:
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    assert not {"torch", "mujoco", "dm_control"} & set(eval(out.strip().splitlines()[-1]))


def test_check_imports_no_numpy() -> None:
    out = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, cwd=ROOT, check=True).stdout
    assert out.strip().splitlines()[-1] == "[]"


def test_simulator_info_lines_go_to_the_log_file(esk_process, tmp_path: Path) -> None:
    proc = esk_process("run", "run.episodes=1", "run.trace.enabled=false", f"hydra.run.dir={tmp_path}")
    assert proc.returncode == 0, proc.stderr
    assert "[INFO]" not in proc.stdout + proc.stderr and "MuJoCo" not in proc.stdout + proc.stderr
    assert "MuJoCo library version" in (tmp_path / "esk.log").read_text()
