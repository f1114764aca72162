"""The engine imports no network library; validating a config that names remote components imports none either."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tests.helpers import imports_in

ROOT = Path(__file__).resolve().parents[2]
NETWORK = ("websockets", "msgpack", "http", "urllib", "socket", "httpx", "requests", "openpi_client")


def test_the_engine_imports_no_network_library() -> None:
    for path, names in imports_in("engine"):
        assert not any(n.split(".")[0] in NETWORK for n in names), f"{path} imports {names}"


def test_esk_check_with_remote_components_stays_light() -> None:
    probe = (
        "import sys; from engine.app.cli import main\n"
        "try: main(['check', 'actor=openpi', 'scheduler=vlm', 'planner=vlm', 'verifier=vlm'])\n"
        "except SystemExit as e: assert not e.code, e.code\n"
        "print([m for m in ('websockets', 'msgpack', 'http.client', 'torch', 'mujoco') if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=120).stdout
    assert out.strip().splitlines()[-1] == "[]"
