"""Learned verifiers trained on more or fewer of an actor's traces, scored on one common set of test traces.

    python benchmarks/agentic_verifier_data.py --verifiers 10_seeds=A/models/verifier 50_seeds=B/models/verifier \
        --test TEST_TRACES --out benchmarks/results/agentic_verifier_data.json

Each ``NAME=DIR`` is an ``esk train learner=verifier`` out dir (``checkpoint/`` + ``metrics.json``). The test traces
(an ``esk run`` run or sweep dir, the oracle judging) must come from seeds no verifier was trained on; they are
only measured on, never used to choose anything. Per verifier: accuracy against the oracle's verdicts overall, per
verdict (of the calls the oracle gave verdict v, the share the model also called v) and per task, the confusion,
and the training run's own held-out figures (its episode split of its training seeds).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from agentic_common import RESULTS, write_json


def _test_sets(test: Path) -> dict[str, list[Any]]:
    """Verifier samples of the test traces, per task (one run dir per task in a sweep)."""
    from learning.agentic.samples import run_config, run_traces, samples_from_runs

    by_task: dict[str, list[Any]] = defaultdict(list)
    for run_dir in sorted({r for r, _ in run_traces([test])}):
        task = str(run_config(run_dir)["task"]["name"])
        by_task[task].extend(samples_from_runs([run_dir], ["verifier"])["verifier"])
    return dict(by_task)


def _predict(ckpt: Path, samples: list[Any]) -> list[str]:
    import torch

    from learning.agentic.deploy import LearnedVerifier
    from learning.agentic.train import verifier_arrays

    ver = LearnedVerifier.load(ckpt)
    x, ids = verifier_arrays(samples, ver.encoder, ver.vocab)
    with torch.no_grad():
        xn = torch.from_numpy(((x - ver.norm["f_mean"]) / ver.norm["f_std"]).astype(np.float32))
        pred = ver.net(xn, torch.from_numpy(ids)).argmax(1).numpy()
    return [ver.classes[i] for i in pred]


def _scores(truth: list[str], pred: list[str]) -> dict[str, Any]:
    per: dict[str, list[bool]] = defaultdict(list)
    conf: dict[str, Counter[str]] = defaultdict(Counter)
    for t, p in zip(truth, pred, strict=True):
        per[t].append(t == p)
        conf[t][p] += 1
    return {
        "calls": len(truth),
        "accuracy": float(np.mean([t == p for t, p in zip(truth, pred, strict=True)])) if truth else None,
        "per_verdict": {v: {"calls": len(ok), "accuracy": float(np.mean(ok))} for v, ok in sorted(per.items())},
        "confusion": {t: dict(c) for t, c in sorted(conf.items())},
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--verifiers", nargs="+", required=True, help="NAME=DIR (an `esk train learner=verifier` out dir)")
    ap.add_argument("--test", required=True, help="run or sweep dir of test traces (seeds no verifier was trained on)")
    ap.add_argument("--out", default=str(RESULTS / "agentic_verifier_data.json"))
    a = ap.parse_args()
    tests = _test_sets(Path(a.test))
    result: dict[str, Any] = {"test": a.test, "test_tasks": {t: len(s) for t, s in tests.items()}, "verifiers": {}}
    for item in a.verifiers:
        name, _, d = item.partition("=")
        metrics = json.loads((Path(d) / "metrics.json").read_text())
        truth, pred, per_task = [], [], {}
        for task, samples in tests.items():
            t, p = [s.label for s in samples], _predict(Path(d) / "checkpoint", samples)
            per_task[task] = _scores(t, p)["accuracy"]
            truth += t
            pred += p
        result["verifiers"][name] = {
            "dir": d,
            "training": {
                k: metrics.get(k) for k in ("train_samples", "eval_samples", "train_episodes", "eval_episodes", "steps", "train_s")
            },
            "training_held_out": {"accuracy": metrics.get("eval_accuracy"), "confusion": metrics.get("eval_confusion")},
            "test": {**_scores(truth, pred), "per_task": per_task},
        }
        print(name, json.dumps(result["verifiers"][name]["test"]), flush=True)
    write_json(Path(a.out), result)
    print(f"wrote {a.out}", flush=True)


if __name__ == "__main__":
    main()
