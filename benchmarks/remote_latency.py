"""Remote components: per-chunk round trip over websocket vs in-process, success remote vs in-process on the
same seeds, and the VLM scheduler's overhead per decision against a zero-latency test server.

    .venv/bin/python benchmarks/remote_latency.py [--episodes 10] [--tasks lift_brick,place_brick] [--repeats 3]

Everything is measured in this one run, interleaved (local call, remote call, local, remote, …), medians
over all samples. The policy server is ``esk serve`` in its own process on 127.0.0.1 (as users run it);
chunk requests are the ones real episodes made (evaluation seeds 100000+), each sent as a fresh copy so no
memo inside the expert is reused. The VLM endpoint is :class:`remote.testing.FakeVLM` (HTTP on loopback,
answers immediately), so what is timed is our client: prompt, schema, JSON, HTTP, parsing, the trace record.
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from engine import AgentLoop, build_components, compose, validate_config
from remote.openpi import OpenPIActor
from remote.params import OpenPIParams
from remote.testing import FakeVLM

SEED = 100_000


class Serve:
    """``esk serve`` as a subprocess on a free port."""

    def __init__(self, *overrides: str) -> None:
        cmd = [
            sys.executable,
            "-c",
            "from engine.app.cli import main; main()",
            "serve",
            *overrides,
            "serve.port=0",
            "hydra.run.dir=.",
            "hydra.output_subdir=null",
            "hydra/job_logging=none",
            "hydra/hydra_logging=none",
        ]
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        for line in self.proc.stdout:  # type: ignore[union-attr]
            match = re.search(r"on ws://127\.0\.0\.1:(\d+)", line)
            if match:
                self.port = int(match.group(1))
                return
        raise RuntimeError("esk serve did not start")

    def close(self) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=20)


class Recording:
    """An actor wrapper that keeps every request (to replay them for timing)."""

    def __init__(self, actor: Any) -> None:
        self.actor, self.requests = actor, []
        self.needs_world, self.horizon = actor.needs_world, actor.horizon

    def available(self) -> bool:
        return True

    def act(self, request: Any) -> Any:
        self.requests.append(request)
        return self.actor.act(request)


def loop_for(overrides: list[str], actor: Any = None) -> tuple[AgentLoop, Any]:
    v = validate_config(compose(overrides))
    c = build_components(v)
    actor = actor(c) if callable(actor) else c.actor
    return AgentLoop(v.compiled, c.env, c.scheduler, actor=actor, verifier=c.verifier, planner=c.planner), c


def chunk_latency(task: list[str], horizon: int, episodes: int, repeats: int) -> dict[str, Any]:
    """Median seconds per chunk: the in-process actor vs the same actor behind ``esk serve``."""
    holder: dict[str, Recording] = {}
    loop, c = loop_for(task, lambda comps: holder.setdefault("rec", Recording(comps.actor)))
    for i in range(episodes):
        loop.run_episode(SEED + i)
    requests = holder["rec"].requests
    server = Serve(*task)
    client = OpenPIActor(OpenPIParams(port=server.port, horizon=horizon), c.env.action_spec.dim)
    assert client.available()
    local, remote = [], []
    try:
        for _ in range(repeats):
            for request in requests:
                a, b = copy.deepcopy(request), copy.deepcopy(request)
                t0 = time.perf_counter()
                c.actor.act(a)
                t1 = time.perf_counter()
                client.act(b)
                t2 = time.perf_counter()
                local.append(t1 - t0)
                remote.append(t2 - t1)
    finally:
        client.close()
        server.close()
        c.env.close()
    lo, re_ = statistics.median(local), statistics.median(remote)
    return {
        "chunks": len(requests),
        "samples": len(local),
        "local_ms": lo * 1e3,
        "remote_ms": re_ * 1e3,
        "ratio": re_ / lo,
        "overhead_ms": (re_ - lo) * 1e3,
    }


def success(task: str, episodes: int) -> dict[str, Any]:
    """Episodes on the same seeds with the in-process expert and with actor=openpi → esk serve, interleaved."""
    server = Serve("actor=expert", f"task={task}")
    try:
        local, lc = loop_for([f"task={task}"])
        remote, rc = loop_for([f"task={task}", "actor=openpi", f"actor.port={server.port}"])
        rows = []
        for i in range(episodes):
            a, b = local.run_episode(SEED + i), remote.run_episode(SEED + i)
            rows.append((a.success, b.success, a.env_steps == b.env_steps, a.wall_s, b.wall_s, b.stats["infra_failures"]))
    finally:
        server.close()
        lc.env.close()
        rc.env.close()
    return {
        "task": task,
        "seeds": f"{SEED}..{SEED + episodes - 1}",
        "local_success": sum(r[0] for r in rows) / episodes,
        "remote_success": sum(r[1] for r in rows) / episodes,
        "same_outcome": sum(r[0] == r[1] and r[2] for r in rows),
        "episodes": episodes,
        "local_wall_s": statistics.median(r[3] for r in rows),
        "remote_wall_s": statistics.median(r[4] for r in rows),
        "remote_infra_failures": sum(r[5] for r in rows),
    }


def vlm_overhead(task: list[str], episodes: int) -> dict[str, Any]:
    """Scheduler seconds per decision: rule vs VLM client against a zero-latency FakeVLM, interleaved."""
    with FakeVLM() as fake:
        rule, rc = loop_for(task)
        vlm, vc = loop_for([*task, "scheduler=vlm", f"scheduler.base_url={fake.base_url}"])
        per_rule, per_vlm, wall_rule, wall_vlm, wins = [], [], [], [], [0, 0]
        for i in range(episodes):
            for loop, per, wall, k in ((rule, per_rule, wall_rule, 0), (vlm, per_vlm, wall_vlm, 1)):
                result = loop.run_episode(SEED + i)
                per.append(result.timers["scheduler"] / max(result.stats["decisions"], 1))
                wall.append(result.wall_s)
                wins[k] += result.success
        rc.env.close()
        vc.env.close()
    r, v = statistics.median(per_rule), statistics.median(per_vlm)
    return {
        "episodes": episodes,
        "rule_ms_per_decision": r * 1e3,
        "vlm_ms_per_decision": v * 1e3,
        "overhead_ms_per_decision": (v - r) * 1e3,
        "episode_wall_ratio": statistics.median(wall_vlm) / statistics.median(wall_rule),
        "rule_success": wins[0] / episodes,
        "vlm_success": wins[1] / episodes,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--tasks", default="lift_brick,place_brick")
    parser.add_argument("--repeats", type=int, default=3, help="passes over the recorded chunk requests")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args()
    out: dict[str, Any] = {"load_average_start": os.getloadavg()[0], "cpus": os.cpu_count()}
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs (cross-process round trips grow with contention)")
    print("per-chunk round trip (median; in-process vs esk serve on loopback, interleaved):")
    for name, task, horizon in (
        ("lift_brick expert", ["actor=expert", "task=lift_brick"], 16),
        ("toy expert", ["task=toy_pick", "env=toy", "actor.horizon=8"], 8),
    ):
        f = out[f"chunk:{name}"] = chunk_latency(task, horizon, min(args.episodes, 5), args.repeats)
        print(
            f"  {name:18s} {f['chunks']} chunks × {args.repeats}: in-process {f['local_ms']:.3f} ms, remote {f['remote_ms']:.3f} ms, "
            f"ratio {f['ratio']:.2f}, overhead {f['overhead_ms']:.3f} ms/chunk"
        )
    print("success on the same seeds (in-process expert vs actor=openpi → esk serve actor=expert):")
    for task in args.tasks.split(","):
        f = out[f"success:{task}"] = success(task, args.episodes)
        print(
            f"  {task:12s} seeds {f['seeds']}: in-process {f['local_success']:.0%}, remote {f['remote_success']:.0%}, "
            f"same outcome and env steps on {f['same_outcome']}/{f['episodes']}; median episode {f['local_wall_s']:.2f} s vs {f['remote_wall_s']:.2f} s"
        )
    print("VLM scheduler client against a zero-latency FakeVLM (HTTP on loopback):")
    for name, task in (("toy_pick", ["task=toy_pick", "env=toy", "actor.horizon=8"]), ("lift_brick", ["task=lift_brick"])):
        f = out[f"vlm:{name}"] = vlm_overhead(task, args.episodes)
        print(
            f"  {name:12s} rule {f['rule_ms_per_decision']:.3f} ms/decision, vlm {f['vlm_ms_per_decision']:.3f} ms/decision "
            f"(overhead {f['overhead_ms_per_decision']:.3f} ms); episode wall ratio {f['episode_wall_ratio']:.2f}; "
            f"success rule {f['rule_success']:.0%}, vlm {f['vlm_success']:.0%}"
        )
    out["load_average_end"] = os.getloadavg()[0]
    print(f"load average at the end {out['load_average_end']:.1f}")
    if args.json:
        args.json.write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
