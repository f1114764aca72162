"""``esk dataset export format=chat RUN_DIR... out=DIR``: scheduler, verifier and planner samples as chat JSONL.

One file per component (``scheduler.jsonl``, ``verifier.jsonl``, ``planner.jsonl``) in the layout TRL's SFT trainer
and the usual Qwen-VL fine-tuning recipes read: a row is ``{"messages": [...], "images": [...], ...}`` with a
``system``, a ``user`` and an ``assistant`` message; every message's ``content`` is a list of parts
``{"type": "text"|"image", "text": …, "image": …}`` (the unused key is null, so every row has one schema). Camera
images are PNG files under ``images/``, referenced by their path relative to ``out`` (in the user message and in
``images``). The assistant turn is the component's answer as JSON (the decision, the verdict, the plan) and the
only turn the loss is meant for: each message carries ``"loss": true|false`` (TRL: ``assistant_only_loss=True``).

Scheduler rows are the teacher schedulers' admitted decisions (``teachers``, the rule scheduler by default); the
user turn is Ψ as prompt text (:func:`engine.runtime.context.to_prompt`, admissible set included).
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

import hydra
import numpy as np
from omegaconf import DictConfig, OmegaConf

from engine import ConfigError
from engine.app.cli import CONFIG
from engine.runtime.context import to_prompt
from learning.agentic.samples import PlannerSample, SchedulerSample, VerifierSample, samples_from_runs

EXPORT_CONFIG = {**CONFIG, "config_name": "export"}
COMPONENTS = ("scheduler", "verifier", "planner")

SYSTEM = {
    "scheduler": "You are the scheduler of an embodied agent loop. Given the compact context (task, phase, plan, artifacts, "
    "errors, recent decisions, budgets, admissible decisions), answer with one decision as JSON: "
    '{"kind": "run_skill", "skill": NAME} or {"kind": "advance"} or {"kind": "finish"}.',
    "verifier": "You are the verifier of an embodied agent. Given the active subgoal, the chunks spent on it and the "
    'observation after the latest action chunk, answer as JSON: {"verdict": "done"|"continue"|FAILURE_CODE, "route": ROUTE}.',
    "planner": "You are the planner of an embodied agent. Given the instruction and the first observation, answer with the "
    'ordered subgoals and an execution budget (action chunks) for each as JSON: {"plan": [...], "budgets": [...]}.',
}


def _text(text: str) -> dict[str, Any]:
    return {"type": "text", "text": text, "image": None}


def _image(path: str) -> dict[str, Any]:
    return {"type": "image", "text": None, "image": path}


def _features_text(obs: dict[str, np.ndarray]) -> str:
    rows = {k: np.round(np.asarray(v, dtype=np.float64).reshape(-1), 4).tolist() for k, v in sorted(obs.items()) if not _is_image(v)}
    return json.dumps(rows)


def _is_image(v: Any) -> bool:
    a = np.asarray(v)
    return a.dtype == np.uint8 and a.ndim == 3


class _Images:
    """Writes camera images once each as PNG under ``out/images/``; returns their paths relative to ``out``."""

    def __init__(self, out: Path) -> None:
        self.out, self.n = out, 0

    def save(self, obs: dict[str, np.ndarray], stem: str) -> list[str]:
        from PIL import Image

        paths = []
        for key, v in sorted(obs.items()):
            if _is_image(v):
                rel = f"images/{stem}_{key.replace('/', '_')}.png"
                (self.out / "images").mkdir(parents=True, exist_ok=True)
                Image.fromarray(np.asarray(v)).save(self.out / rel)
                paths.append(rel)
                self.n += 1
        return paths


def _row(component: str, user: list[dict[str, Any]], answer: dict[str, Any], images: list[str], meta: dict[str, Any]) -> dict[str, Any]:
    return {
        "messages": [
            {"role": "system", "content": [_text(SYSTEM[component])], "loss": False},
            {"role": "user", "content": user, "loss": False},
            {"role": "assistant", "content": [_text(json.dumps(answer, sort_keys=True))], "loss": True},
        ],
        "images": images,
        "component": component,
        **meta,
    }


def scheduler_row(s: SchedulerSample) -> dict[str, Any]:
    """A scheduler sample as a chat row (Ψ as prompt text → the decision)."""
    answer = {k: v for k, v in s.decision.items() if k in ("kind", "skill", "payload")}
    return _row("scheduler", [_text(to_prompt(s.context))], answer, [], {"episode": s.episode, "step": s.step})


def verifier_row(s: VerifierSample, images: _Images, stem: str) -> dict[str, Any]:
    """A verifier sample as a chat row (camera images + features + subgoal → the verdict)."""
    paths = images.save(s.observation, stem)
    text = (
        f"Task: {s.instruction}\nPlan: {json.dumps(s.plan)}\nActive subgoal ({s.subgoal_index}): {s.subgoal}\n"
        f"Chunks spent on it: {s.chunks_on_subgoal}\nObservation: {_features_text(s.observation)}"
    )
    answer = {"verdict": s.label, "route": s.route}
    return _row("verifier", [*(_image(p) for p in paths), _text(text)], answer, paths, {"episode": s.episode, "step": s.step})


def planner_row(s: PlannerSample, images: _Images, stem: str) -> dict[str, Any]:
    """A planner sample as a chat row (instruction + first observation → plan and chunk budgets)."""
    paths = images.save(s.observation, stem)
    text = f"Instruction: {s.instruction}\nObservation: {_features_text(s.observation)}"
    return _row(
        "planner",
        [*(_image(p) for p in paths), _text(text)],
        {"plan": s.plan, "budgets": s.budgets},
        paths,
        {"episode": s.episode, "step": 0},
    )


def export_chat(
    runs: list[str], out: str | Path, components: list[str] | None = None, teachers: list[str] | None = None, log: Any = print
) -> dict[str, int]:
    """Write ``out/<component>.jsonl`` (+ ``images/``); return the row counts."""
    comps = list(components or COMPONENTS)
    bad = [c for c in comps if c not in COMPONENTS]
    if bad:
        raise ConfigError("components", f"unknown component {bad[0]!r}", hint=f"choose from {list(COMPONENTS)}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    samples = samples_from_runs(runs, comps)
    images = _Images(out)
    teach = set(teachers or ["rule"])
    counts = {}
    for comp in comps:
        rows = []
        for i, s in enumerate(samples[comp]):
            if comp == "scheduler":
                if s.blocked is None and s.scheduler in teach and s.label != "invalid":
                    rows.append(scheduler_row(s))
            elif comp == "verifier":
                rows.append(verifier_row(s, images, f"verifier_{i:06d}"))
            else:
                rows.append(planner_row(s, images, f"planner_{i:06d}"))
        tmp = out / f"{comp}.jsonl.tmp"
        with tmp.open("w", encoding="utf-8") as f:
            for r in rows:
                f.write(json.dumps(r) + "\n")
        os.replace(tmp, out / f"{comp}.jsonl")
        counts[comp] = len(rows)
    log(f"exported {counts} chat rows, {images.n} images → {out}")
    return counts


@hydra.main(**EXPORT_CONFIG)
def export_app(cfg: DictConfig) -> None:
    """``esk dataset export``."""
    c = OmegaConf.to_container(cfg, resolve=True)
    assert isinstance(c, dict)
    if c.get("format") != "chat":
        raise ConfigError("format", f"unknown export format {c.get('format')!r}", hint="format=chat")
    if not c.get("runs"):
        raise ConfigError("runs", "no run dirs given", hint="esk dataset export format=chat RUN_DIR... out=DIR")
    if not c.get("out"):
        raise ConfigError("out", "no output dir given", hint="esk dataset export format=chat RUN_DIR... out=DIR")
    export_chat([str(r) for r in c["runs"]], c["out"], c.get("components"), c.get("teachers"), log=lambda m: print(m, flush=True))


def main(words: list[str], flags: list[str]) -> None:
    """``esk dataset export RUN_DIR... key=value...`` (called by :func:`learning.build.main`)."""
    from learning.build import run_dir_argv

    sys.argv = run_dir_argv(sys.argv[0], flags, words)
    export_app()
