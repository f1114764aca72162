"""A perception's error per task and subgoal on the episodes it held out: where its object and target estimates are off.

    .venv/bin/python benchmarks/learning_vision_perception.py --perception DIR/checkpoint --data DS_DIR

Reads the perception's own held-out episodes (``eval_episodes`` in its config) of the camera dataset it was
trained on, estimates every frame and compares with the recorded true poses (``privileged.*``: training targets,
read here for scoring only). Prints, per task, the median 3-D and xy errors of the object and target estimates, and
per subgoal that names a target its xy and z errors.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    from learning.lerobot import open_dataset
    from learning.vision_policy import Perception, estimate_dataset
    from learning.vision_train import aux_of

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--perception", required=True)
    p.add_argument("--data", required=True)
    args = p.parse_args()
    perception = Perception.load(args.perception)
    ds = open_dataset(args.data)
    held = np.asarray(perception.config["eval_episodes"], dtype=np.int64)
    names = np.asarray(ds.episodes.to_pydict()["task_name"])
    pos, _, tpos = estimate_dataset(perception, ds, held, lambda m: None)
    truth, found = aux_of(ds)
    episode = ds.frames.column("episode_index").to_numpy()
    texts = np.asarray([ds.tasks[i] for i in ds.frames.column("task_index").to_numpy()])

    def mm(a: np.ndarray, b: np.ndarray) -> float:
        return float(1000 * np.median(np.linalg.norm(a - b, axis=1)))

    for task in sorted(set(names[held])):
        rows = np.flatnonzero(np.isin(episode, held[names[held] == task]))
        o, t = rows[found[rows, 0] > 0], rows[found[rows, 1] > 0]
        line = f"{task}: {int((names[held] == task).sum())} held-out episodes; object {mm(pos[o], truth[o, :3]):.1f} mm (xy {mm(pos[o, :2], truth[o, :2]):.1f})"
        if len(t) and perception.target:
            line += f"; target {mm(tpos[t], truth[t, 7:]):.1f} mm (xy {mm(tpos[t, :2], truth[t, 7:9]):.1f})"
            for s in sorted(set(texts[t])):
                r = t[texts[t] == s]
                line += f"\n  {s}: target xy {mm(tpos[r, :2], truth[r, 7:9]):.1f} mm, z {float(1000 * np.median(np.abs(tpos[r, 2] - truth[r, 9]))):.1f} mm"
        print(line)


if __name__ == "__main__":
    main()
