"""Killed runs: SIGKILL mid-run loses at most the running episode; a sweep's workers die with their parent.

Event-driven: each test waits for what it needs (the progress line of a finished episode, a worker's first
write), never for a fixed time; the deadlines only bound a hung run.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from engine.record.trace import read_trace

ESK = str(Path(sys.executable).parent / "esk")
ROOT = Path(__file__).resolve().parents[2]
DEADLINE_S = 600  # only a hung run gets near it


def start(*args: str) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}  # progress lines arrive as they are printed
    return subprocess.Popen(
        [ESK, *args], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, stdin=subprocess.DEVNULL, text=True, cwd=ROOT, env=env
    )


def wait_for_line(proc: subprocess.Popen[str], prefix: str) -> str:
    assert proc.stdout is not None
    for line in proc.stdout:
        if line.startswith(prefix):
            return line
    raise AssertionError(f"the run ended (exit {proc.wait()}) before printing {prefix!r}")


def test_a_killed_run_leaves_readable_traces_and_resumes(tmp_path: Path) -> None:
    """SIGKILL right after episode 2 finished: every trace reads back (the running one as a prefix), no row is lost."""
    args = ["run", "task=put_box_in_zone", "run.episodes=40", "run.progress=false", f"hydra.run.dir={tmp_path}"]
    proc = start(*args)
    try:
        wait_for_line(proc, "episode 2 seed 2:")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=DEADLINE_S)
    traces = sorted((tmp_path / "traces").glob("*.jsonl"))
    assert len(traces) >= 3
    for path in traces:
        read_trace(path)  # never raises: at worst a truncated prefix
    summary = json.loads((tmp_path / "summary.json").read_text())  # never half-written
    assert not summary["complete"]
    rows = [json.loads(x) for x in (tmp_path / "episodes.jsonl").read_text().splitlines()[1:] if x.endswith("}")]
    assert [r["episode"] for r in rows][:3] == [0, 1, 2]  # every finished episode was recorded when it finished
    n = len(traces)
    rerun = subprocess.run(
        [ESK, *args[:2], f"run.episodes={n}", *args[3:]],
        capture_output=True,
        text=True,
        stdin=subprocess.DEVNULL,
        timeout=DEADLINE_S,
        cwd=ROOT,
        check=False,
    )
    assert rerun.returncode == 0, rerun.stderr
    final = json.loads((tmp_path / "summary.json").read_text())
    assert [e["episode"] for e in final["episodes"]][:n] == list(range(n)) and final["complete"]
    assert all(read_trace(p).end is not None for p in traces)  # the interrupted episode was run again, from its start


def children(pid: int) -> list[int]:
    """Pids whose parent is ``pid`` (from /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def test_sweep_workers_die_with_their_parent(tmp_path: Path) -> None:
    """Kill only the sweep's main process (as the OOM killer does): its joblib workers stop instead of writing on."""
    proc = start(
        "run",
        "-m",
        "+experiment=toy",
        "seed=0,1",
        "run.episodes=100000",
        "run.trace.enabled=false",
        "hydra/launcher=local",
        "hydra.launcher.n_jobs=2",
        f"hydra.sweep.dir={tmp_path}",
    )
    try:
        deadline = time.monotonic() + DEADLINE_S
        while len(list(tmp_path.rglob("episodes.jsonl"))) < 2:  # both workers have claimed their run dir
            assert proc.poll() is None and time.monotonic() < deadline, "the sweep did not start"
            time.sleep(0.05)
        workers = children(proc.pid)
        assert workers, "no worker processes"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=DEADLINE_S)
    deadline = time.monotonic() + 60
    while any(alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    survivors = [w for w in workers if alive(w)]
    for w in survivors:
        os.kill(w, signal.SIGKILL)  # leave nothing behind, then fail
    assert survivors == []


KILL_AT_DECISION = """
import os, signal, sys
from engine.app.config import compose, validate_config
from engine.app.runner import build_loop
from engine.plugins import load_all
from engine.record.trace import TraceWriter
from engine.runtime.events import DecisionMade

load_all()
loop, _ = build_loop(validate_config(compose(["+experiment=toy"])))
n = int(sys.argv[2])


class KillAt:
    seen = 0

    def on_event(self, ev):
        if isinstance(ev, DecisionMade):
            KillAt.seen += 1
            if KillAt.seen == n:
                os.kill(os.getpid(), signal.SIGKILL)


writer = TraceWriter(sys.argv[1])
loop.run_episode(3, observers=[writer] + ([KillAt()] if n else []))
writer.close()
"""


def timeless(data: object) -> object:
    """An event without its timings (the only thing two runs of one seed differ in)."""
    if isinstance(data, dict):
        return {k: timeless(v) for k, v in data.items() if k not in ("seconds", "wall_s", "time_s")}
    return [timeless(v) for v in data] if isinstance(data, list) else data


def test_sigkill_loses_at_most_the_decision_being_made(tmp_path: Path) -> None:
    """Killed as decision 12 starts: the trace on disk is exactly the complete trace up to decision 12."""
    full, killed = tmp_path / "full" / "t.jsonl", tmp_path / "killed" / "t.jsonl"
    for path, n in ((full, 0), (killed, 12)):
        proc = subprocess.run(
            [sys.executable, "-c", KILL_AT_DECISION, str(path), str(n)],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=DEADLINE_S,
            check=False,
        )
        assert proc.returncode == (-signal.SIGKILL if n else 0), proc.stderr
    lines = [timeless(json.loads(x)) for x in full.read_text().splitlines()]
    decisions = [i for i, event in enumerate(lines) if event["type"] == "decision"]
    on_disk = [timeless(json.loads(x)) for x in killed.read_text().splitlines()]
    assert on_disk == lines[: decisions[11]]  # everything before decision 12, nothing torn
    trace = read_trace(killed)
    assert not trace.truncated and trace.end is None
    sidecar = killed.with_suffix(".arrays").read_bytes()
    assert full.with_suffix(".arrays").read_bytes().startswith(sidecar)  # every array a line on disk references is there
    assert all(trace.value(e) is not None for e in trace.events if e.type == "artifact")
