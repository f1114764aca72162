"""``esk replay TRACE``: re-execute an episode's recorded chunks on a fresh env and check that the physics
state at every chunk boundary and the outcome match the recording bit for bit.

The run's own ``config.yaml`` (beside ``traces/``) rebuilds the env; the trace gives the seed, the executed
actions (``run.trace.values=true``) and the perturbations; the states saved beside it (``<trace>.states``)
are the reference. A physical fault that fired after a chunk is taken from the recording (the saved state
after it is restored) and said so. Exit 0 when everything matches, 1 at the first difference.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import yaml
from omegaconf import DictConfig

from engine.app.cli import CONFIG
from engine.errors import ConfigError

PHYSICAL = ("drop_held", "push", "diverge")


def _chunks(trace: Any) -> list[tuple[np.ndarray, int, bool]]:
    """(actions executed, env steps after, perturbed after) for every executed chunk, in order."""
    from engine.runtime.events import ArtifactWritten, ChunkExecuted, FaultInjected

    out, pending, perturbed = [], None, False
    for ev in trace.events:
        if isinstance(ev, ArtifactWritten) and isinstance(ev.value, dict) and ev.value.get("__type__") == "ActionChunk":
            pending = trace.value(ev)["actions"]
        elif isinstance(ev, FaultInjected) and ev.kind in PHYSICAL:
            perturbed = True
        elif isinstance(ev, ChunkExecuted):
            if pending is None:
                raise ConfigError(
                    "replay.trace",
                    f"a chunk ran at step {ev.step} but its actions are not in the trace",
                    value=str(trace.path),
                    hint="record with run.trace.values=true",
                )
            out.append((np.asarray(pending)[: ev.executed], ev.env_steps, perturbed))
            pending, perturbed = None, False
    return out


def replay(trace_path: str | Path, echo: Any = print) -> dict[str, Any]:
    """Replay one trace; return the outcome (``identical``, ``chunks``, ``first_difference``…)."""
    from engine.app.config import validate_config
    from engine.app.runner import build_components
    from engine.plugins import load_all
    from engine.record.trace import read_trace

    load_all()
    path = Path(trace_path)
    if not path.is_file():
        raise ConfigError(
            "replay.trace", f"no trace file '{path}'", value=str(path), hint="usage: esk replay RUN_DIR/traces/episode_0000.jsonl"
        )
    trace = read_trace(path)
    config = path.parent.parent / "config.yaml"
    if not config.is_file():
        raise ConfigError(
            "replay.trace",
            f"no config.yaml in the run dir {config.parent}",
            value=str(path),
            hint="replay a trace inside the run dir esk run wrote",
        )
    resolved = yaml.safe_load(config.read_text(encoding="utf-8"))
    resolved["faults"] = []  # perturbations come from the recording
    env = build_components(validate_config(resolved)).env
    try:
        return _compare(env, trace, echo)
    finally:
        env.close()


def _compare(env: Any, trace: Any, echo: Any) -> dict[str, Any]:
    try:
        saved = env.saved_states(trace.path)
    except FileNotFoundError as e:
        raise ConfigError("replay.trace", str(e), value=str(trace.path)) from None
    chunks = _chunks(trace)
    env.reset(int(trace.header.seed))
    result: dict[str, Any] = {"chunks": len(chunks), "states": len(saved), "perturbations": 0, "identical": True, "first_difference": None}

    def same(i: int, where: str) -> bool:
        ref = saved[i][1].physics
        now = env.state().physics
        if np.array_equal(now, ref):
            return True
        diff = float(np.nanmax(np.abs(now - ref))) if now.shape == ref.shape else float("inf")
        result.update(identical=False, first_difference={"state": i, "where": where, "max_abs_diff": diff})
        return False

    if not same(0, "after reset"):
        return result
    for i, (actions, env_steps, perturbed) in enumerate(chunks):
        if i + 1 >= len(saved):
            break
        for action in actions:
            env.step(action)
        if perturbed:
            env.restore(saved[i + 1][1])
            result["perturbations"] += 1
        if env.steps != env_steps or not same(i + 1, f"after chunk {i + 1} (env step {env_steps})"):
            result["identical"] = False
            return result
    end = trace.end
    result["success"] = bool(env.evaluate())
    result["recorded_success"] = None if end is None else bool(end.success)
    result["outcome_matches"] = result["success"] == result["recorded_success"]
    result["env_steps"] = env.steps
    return result


@hydra.main(**CONFIG)
def replay_app(cfg: DictConfig) -> None:
    """``esk replay TRACE``."""
    trace = (cfg.get("replay") or {}).get("trace")
    if not trace:
        raise ConfigError("replay.trace", "no trace given", hint="usage: esk replay RUN_DIR/traces/episode_0000.jsonl")
    r = replay(trace)
    if r["identical"] and r.get("outcome_matches"):
        note = f", {r['perturbations']} perturbation(s) taken from the recording" if r["perturbations"] else ""
        print(
            f"replay {trace}: {r['chunks']} chunks, {r['env_steps']} env steps — physics bit-identical at every chunk boundary{note}; outcome {'success' if r['success'] else 'failure'} as recorded"
        )
        return
    if not r["identical"]:
        d = r["first_difference"]
        sys.stderr.write(f"esk: replay {trace}: physics differ {d['where']} (max |Δ| {d['max_abs_diff']:.3g})\n")
    else:
        sys.stderr.write(f"esk: replay {trace}: physics identical but outcome {r['success']} != recorded {r['recorded_success']}\n")
    sys.exit(1)
