"""A perception's error per task and subgoal on the episodes it held out: where its object and target estimates are off.

    .venv/bin/python benchmarks/learning_vision_perception.py --perception DIR/checkpoint --data DS_DIR

Reads the perception's own held-out episodes (``eval_episodes`` in its config) of the camera dataset it was
trained on, estimates every frame and compares with the recorded true poses (``privileged.*``: training targets,
read here for scoring only). Prints, per task, the median 3-D and xy errors of the object and target estimates, and
per subgoal that names a target its xy and z errors. A memory name (the dataset's ``memory``: ``cued_zone``,
``box_start``) is estimated as the vision policy deploys it, from each episode's first frame (an entity-query
perception); its line gives that one answer's xy error per held-out episode.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    from learning.lerobot import open_dataset
    from learning.samples import request_rows
    from learning.vision_policy import Perception, estimate_dataset, memory_names
    from learning.vision_train import aux_of, row_roles

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--perception", required=True)
    p.add_argument("--data", required=True)
    args = p.parse_args()
    perception = Perception.load(args.perception)
    ds = open_dataset(args.data)
    held = np.asarray(perception.config["eval_episodes"], dtype=np.int64)
    names = np.asarray(ds.episodes.to_pydict()["task_name"])
    memory = memory_names(perception, ds)
    pos, _, tpos = estimate_dataset(perception, ds, held, lambda m: None, memory=memory)
    truth, found = aux_of(ds)
    episode = ds.frames.column("episode_index").to_numpy()
    texts = np.asarray([ds.tasks[i] for i in ds.frames.column("task_index").to_numpy()])

    def mm(a: np.ndarray, b: np.ndarray) -> float:
        return float(1000 * np.median(np.linalg.norm(a - b, axis=1)))

    for task in sorted(set(names[held])):
        rows = np.flatnonzero(np.isin(episode, held[names[held] == task]))
        o, t = rows[found[rows, 0] > 0], rows[found[rows, 1] > 0]
        line = f"{task}: {int((names[held] == task).sum())} held-out episodes; object {mm(pos[o], truth[o, :3]):.1f} mm (xy {mm(pos[o, :2], truth[o, :2]):.1f})"
        t = t if perception.target else t[:0]
        if len(t):
            line += f"; target {mm(tpos[t], truth[t, 7:]):.1f} mm (xy {mm(tpos[t, :2], truth[t, 7:9]):.1f})"
        for s in sorted(set(texts[o]) | set(texts[t])):  # per subgoal: where in the task the estimates are off
            r, q = o[texts[o] == s], t[texts[t] == s]
            parts = [f"object xy {mm(pos[r, :2], truth[r, :2]):.1f} mm"] if len(r) else []
            if len(q):
                parts.append(
                    f"target xy {mm(tpos[q, :2], truth[q, 7:9]):.1f} mm, z {float(1000 * np.median(np.abs(tpos[q, 2] - truth[q, 9]))):.1f} mm"
                )
            line += f"\n  {s}: {', '.join(parts)}"
        print(line)
    targets = np.asarray(row_roles(request_rows(ds))[1], dtype=object)
    for name in memory:  # one answer an episode: the first frame's, at the first row whose subgoal targets the name
        named = np.flatnonzero(np.isin(episode, held) & (targets == name) & (found[:, 1] > 0))
        first = named[np.unique(episode[named], return_index=True)[1]]
        if len(first):
            xy = 1000 * np.linalg.norm(tpos[first, :2] - truth[first, 7:9], axis=1)
            print(
                f"{name} (remembered from the first frame): {len(first)} held-out episodes, xy {np.median(xy):.1f} mm median, "
                f"{int((xy < 20).sum())} within 2 cm, {int((xy < 50).sum())} within 5 cm"
            )


if __name__ == "__main__":
    main()
