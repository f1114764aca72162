"""The learned verifier with the camera image: accuracy against the oracle and closed-loop success, against the same
verifier without the image.

    nice -n 19 .venv/bin/python benchmarks/agentic_vision.py --out benchmarks/results/agentic_vision.json

lift_brick with ``env.vision=true env.prop_features=false``: the observation holds the robot's readings and the
``front_close`` camera image (84×84), no object poses. Traced runs (rule scheduler, expert actor, oracle verifier):
30 clean (seeds 0–29) and 30 with a dropped brick (p = 0.5, seeds 1000–1029) for training, 20 with a dropped brick
(seeds 100000–100019) for evaluation. Two verifiers, same data, same steps, seed 0: ``image`` (a small CNN's
keypoints + the robot's readings + the subgoal's words) and ``blind`` (the readings and words only: what the
features verifier has left without object poses). Reported: held-out accuracy against the oracle and confusion, then
closed loop with ``verifier=learned`` in place of the oracle on the evaluation seeds.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np
from agentic_common import DROP_DMC, RESULTS, closed_loop, run_into, write_json

VISION = ["task=lift_brick", "env.vision=true", "env.prop_features=false"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="/work/data/agentic/vision/lift_brick")
    ap.add_argument("--train", type=int, default=30)
    ap.add_argument("--eval", type=int, default=20)
    ap.add_argument("--steps", type=int, default=1500)
    ap.add_argument("--out", default=str(RESULTS / "agentic_vision.json"))
    a = ap.parse_args()
    import torch
    from omegaconf import OmegaConf

    from learning.agentic.deploy import LearnedVerifier
    from learning.agentic.samples import samples_from_runs
    from learning.agentic.train import confusion, train_verifier, verifier_arrays, verifier_images

    root = Path(a.data)
    t0 = time.perf_counter()
    for name, extra, n in (
        ("clean", ["seed=0"], a.train),
        ("drop", ["seed=1000", DROP_DMC], a.train),
        ("eval", ["seed=100000", DROP_DMC], a.eval),
    ):
        run_into(root / name, [*VISION, *extra, f"run.episodes={n}"])
    result: dict[str, Any] = {
        "task": "lift_brick",
        "overrides": VISION,
        "train_episodes": {"clean": a.train, "drop": a.train},
        "eval_episodes": a.eval,
        "seeds": "train 0-29 (clean), 1000-1029 (dropped brick); eval 100000-100019 (dropped brick)",
        "collect_s": round(time.perf_counter() - t0, 1),
        "steps": a.steps,
    }
    base = OmegaConf.to_container(OmegaConf.load(Path(__file__).resolve().parents[1] / "conf" / "learner" / "verifier.yaml"))
    assert isinstance(base, dict)
    ev = samples_from_runs([root / "eval"], ["verifier"])["verifier"]
    for arm, image in (("image", "front_close"), ("blind", None)):
        out = root / "models" / arm
        cfg = {**base, "steps": a.steps, "batch_size": 64, "image": image}
        m = train_verifier(cfg, [str(root / "clean"), str(root / "drop")], out, seed=0)
        ver = LearnedVerifier.load(out / "checkpoint")
        x, ids = verifier_arrays(ev, ver.encoder, ver.vocab)
        xn = torch.from_numpy((x - ver.norm["f_mean"]) / ver.norm["f_std"]).float()
        extra = (torch.from_numpy(verifier_images(ev, image)),) if image else ()
        with torch.no_grad():
            pred = ver.net(xn, torch.from_numpy(ids), *extra).argmax(1).numpy()
        truth = [ver.classes.index(s.label) if s.label in ver.classes else -1 for s in ev]
        acc = sum(int(p == t) for p, t in zip(pred.tolist(), truth, strict=True)) / max(len(ev), 1)
        known = [i for i, t in enumerate(truth) if t >= 0]
        conf = confusion(np.array([truth[i] for i in known]), pred[known], ver.classes)
        loop = closed_loop(
            [*VISION, "seed=100000", DROP_DMC, "verifier=learned", f"verifier.checkpoint={out / 'checkpoint'}"],
            [100000 + i for i in range(a.eval)],
        )
        result[arm] = {"training": m, "eval_accuracy": acc, "eval_calls": len(ev), "eval_confusion": conf, "closed_loop": loop}
        print(f"{arm}: accuracy {acc:.3f} on {len(ev)} calls, closed loop {loop}", flush=True)
        write_json(Path(a.out), result)
    result["oracle_closed_loop"] = closed_loop([*VISION, "seed=100000", DROP_DMC], [100000 + i for i in range(a.eval)])
    result["wall_s"] = round(time.perf_counter() - t0, 1)
    write_json(Path(a.out), result)
    print(f"oracle: {result['oracle_closed_loop']}", flush=True)


if __name__ == "__main__":
    main()
