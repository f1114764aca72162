"""``esk train learner=vision_actor data=DIR``: the vision actor's samples, model and loss for the shared loop.

A sample is a frame's request as the deployed actor gets it: the camera image (decoded from the dataset's video,
cropped to ``learner.crop``), proprioception, subgoal text, its index and chunks spent, task name. The dataset
must hold no object pose among its observations (collect with ``env.vision=true``: ``prop_features`` is then
off). Loss: masked L1 on the action chunk (labels cut at the subgoal boundary) plus ``learner.aux_weight``
times an L1 on the subgoal object's pose (predicted from the keypoints alone) and, with ``learner.target``, on its
target's position, whose targets are the ``privileged.*`` columns (training targets only; the network never reads a pose).

``learner.query=entity`` trains a *perception* for ``learner=vision_policy`` instead: the text is one entity's name
(``red_box``), never a whole subgoal, and the loss is the L1 on that entity's pose alone, each frame asked about one of
the entities it recorded a true pose for, chosen at random. A subgoal naming two boxes conditions the feature maps on
both, and their keypoints then follow the box in the hand; a query naming one entity cannot mix them up. Such a
checkpoint has no trained action head, and :class:`learning.vision_actor.VisionActor` refuses to act with it.
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np

from engine import ConfigError
from learning import features as F
from learning import vision as V
from learning.lerobot import FEATURE_PREFIX, IMAGE_PREFIX, PRIVILEGED_PREFIX, LeRobotDataset
from learning.train import Job, base_config, masked_l1, row_tasks, split_episodes, vocabulary


def cameras_of(ds: LeRobotDataset, learner: dict[str, Any]) -> list[str]:
    """The dataset's video keys the actor reads (``learner.cameras`` or all), checked against ``learner.crop``."""
    have = sorted(k for k, f in ds.info["features"].items() if f["dtype"] == "video")
    if not have:
        raise ConfigError(str(ds.root / "meta" / "info.json"), "features: no camera video", hint="collect with env.vision=true")
    want = [IMAGE_PREFIX + c if not c.startswith(IMAGE_PREFIX) else c for c in (learner.get("cameras") or have)]
    missing = [c for c in want if c not in have]
    if missing:
        raise ConfigError("learner.cameras", f"{missing} not in the dataset (it has {have})")
    top, left, h, w = (int(v) for v in learner["crop"])
    for c in want:
        height, width = ds.info["features"][c]["shape"][:2]
        if top < 0 or left < 0 or top + h > height or left + w > width:
            raise ConfigError("learner.crop", f"[{top}, {left}, {h}, {w}] leaves the {height}x{width} image of {c}")
    return want


def refuse_poses(ds: LeRobotDataset, state_keys: list[str]) -> None:
    """A vision dataset's observations are proprioception only (the actor must find objects in pixels)."""
    poses = sorted(
        k[len(FEATURE_PREFIX) :] for k in ds.info["features"] if k.startswith(FEATURE_PREFIX) and k[len(FEATURE_PREFIX) :] not in state_keys
    )
    if poses:
        raise ConfigError(
            str(ds.root / "meta" / "info.json"),
            f"features: the observations carry object poses ({', '.join(poses[:3])}); a vision actor must not see them",
            hint="collect with env.vision=true and env.prop_features unset",
        )


def episode_images(ds: LeRobotDataset, cameras: list[str], episode: int, box: list[int], margin: int) -> np.ndarray:
    """One episode's frames, cropped (with the shift margin): (frames, 3·cameras, h + 2m, w + 2m) uint8."""
    n = ds.episodes.column("dataset_to_index")[episode].as_py() - ds.episodes.column("dataset_from_index")[episode].as_py()
    parts = []
    for cam in cameras:
        frames = ds.video(cam, episode)
        if len(frames) != n:
            raise ConfigError(str(ds.root / "videos" / cam), f"episode {episode}: {len(frames)} video frames for {n} dataset frames")
        parts.append(V.crop(frames, box, margin))
    return np.concatenate(parts, axis=1)


def decode_images(
    ds: LeRobotDataset, cameras: list[str], rows: np.ndarray, episode: np.ndarray, start: np.ndarray, box: list[int], margin: int
) -> np.ndarray:
    """The frames of the dataset rows ``rows``, cropped: (len(rows), 3·cameras, h + 2m, w + 2m) uint8, row by row.
    ``episode`` is each dataset row's episode index, ``start`` each episode's first row; each episode is decoded once."""
    h, w = box[2], box[3]
    out = np.zeros((len(rows), 3 * len(cameras), h + 2 * margin, w + 2 * margin), dtype=np.uint8)
    of = episode[rows]
    for e in np.unique(of).tolist():
        at = np.flatnonzero(of == e)
        out[at] = episode_images(ds, cameras, e, box, margin)[rows[at] - start[e]]
    return out


def strided(rows: np.ndarray, episode: np.ndarray, start: np.ndarray, stride: int) -> np.ndarray:
    """The rows among ``rows`` that are every ``stride``-th frame of their episode (from its first)."""
    return rows[(rows - start[episode[rows]]) % stride == 0] if stride > 1 else rows


def remembered_frames(found: np.ndarray, memory: np.ndarray, episode: np.ndarray, start: np.ndarray, first: int) -> np.ndarray:
    """Keep a memory name's true pose (``found[:, memory]``, in place) on the ``first`` frames of each episode only,
    and return the rows that keep one. A memory name (the cue's zone, the box's start) is asked of the episode's
    first frame when deployed: later frames no longer show it (the cue is dark, the box has moved)."""
    early = np.arange(len(episode)) - start[episode] < first
    found[~early[:, None] & np.isin(np.arange(found.shape[1]), memory)[None]] = False
    return np.flatnonzero(found[:, memory].any(1))


def row_roles(req: dict[str, Any]) -> tuple[list[str | None], list[str | None]]:
    """Each frame's subgoal object and target names (:func:`learning.features.roles`), from the dataset's request
    fields (:func:`learning.samples.request_rows`)."""
    memo: dict[tuple[str, str, int], tuple[str | None, str | None]] = {}
    objects: list[str | None] = []
    targets: list[str | None] = []
    for key in zip(req["plan"], req["subgoal"], req["subgoal_index"].tolist()):
        if key not in memo:
            memo[key] = F.roles(key[1], json.loads(key[0]), key[2])
        objects.append(memo[key][0])
        targets.append(memo[key][1])
    return objects, targets


def recorded_entities(ds: LeRobotDataset) -> list[str]:
    """The entities the dataset recorded a true pose (position and yaw) of."""
    return sorted(
        k[len(PRIVILEGED_PREFIX) : -len("/position")]
        for k in ds.info["features"]
        if k.startswith(PRIVILEGED_PREFIX) and k.endswith("/position") and f"{k[: -len('/position')]}/yaw" in ds.info["features"]
    )


def entity_targets(ds: LeRobotDataset) -> tuple[list[str], np.ndarray, np.ndarray]:
    """For ``learner.query=entity``: the entities the dataset recorded a true pose of, their auxiliary targets
    (entities, N, AUX_DIM) (:func:`learning.vision.aux_targets`) and where each was recorded (N, entities)."""
    names = recorded_entities(ds)
    n = ds.frames.num_rows
    aux, found = np.zeros((len(names), n, V.AUX_DIM), np.float32), np.zeros((n, len(names)), bool)
    for e, name in enumerate(names):
        pos, yaw = ds.column(f"{PRIVILEGED_PREFIX}{name}/position"), ds.column(f"{PRIVILEGED_PREFIX}{name}/yaw").reshape(n)
        found[:, e] = ~(np.isnan(pos).any(1) | np.isnan(yaw))
        aux[e, found[:, e]] = V.aux_targets(pos[found[:, e]], yaw[found[:, e]])
    return names, aux, found


def masked_stats(values: np.ndarray, masks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-column mean and std (N, D) over the rows a mask (N, D) keeps; std 1 for a column no row keeps."""
    count = np.maximum(masks.sum(0), 1.0)
    mean = (values * masks).sum(0) / count
    std = np.maximum(np.sqrt((((values - mean) * masks) ** 2).sum(0) / count), 1e-3)
    std[masks.sum(0) == 0] = 1.0
    return mean, std


def aux_of(ds: LeRobotDataset) -> tuple[np.ndarray, np.ndarray]:
    """Auxiliary targets (N, AUX_DIM + TARGET_DIM) and their masks (N, 2), 0 where no true pose was recorded.

    Columns: the subgoal object's pose (:func:`learning.vision.aux_targets`), then its target's position; mask
    column 0 is the object's, 1 the target's (a subgoal such as ``lift brick`` names none).
    """
    from learning.samples import request_rows

    n = ds.frames.num_rows
    aux, mask = np.zeros((n, V.AUX_DIM + V.TARGET_DIM), np.float32), np.zeros((n, 2), np.float32)
    groups: dict[tuple[str | None, str | None], list[int]] = {}
    for i, key in enumerate(zip(*row_roles(request_rows(ds)))):
        groups.setdefault(key, []).append(i)
    cache: dict[str, np.ndarray] = {}

    def column(key: str) -> np.ndarray | None:
        if key not in ds.info["features"]:
            return None
        if key not in cache:
            cache[key] = ds.column(key)
        return cache[key]

    for (obj, target), rows in groups.items():
        r = np.asarray(rows)
        pos, yaw = column(f"{PRIVILEGED_PREFIX}{obj}/position"), column(f"{PRIVILEGED_PREFIX}{obj}/yaw")
        if obj is not None and pos is not None and yaw is not None:
            ok = r[~np.isnan(pos[r]).any(1)]
            aux[ok, : V.AUX_DIM] = V.aux_targets(pos[ok], yaw[ok])
            mask[ok, 0] = 1.0
        tpos = column(f"{PRIVILEGED_PREFIX}{target}/position")
        if target is not None and tpos is not None:
            ok = r[~np.isnan(tpos[r]).any(1)]
            aux[ok, V.AUX_DIM :] = tpos[ok]
            mask[ok, 1] = 1.0
    return aux, mask


def aux_mask(mask: np.ndarray, aux_dim: int) -> np.ndarray:
    """Per-output masks (N, aux_dim) from :func:`aux_of`'s (N, 2): the object's for its 7 outputs, the target's for the rest."""
    return np.concatenate([np.repeat(mask[:, :1], V.AUX_DIM, 1), np.repeat(mask[:, 1:], aux_dim - V.AUX_DIM, 1)], axis=1)


def vision_job(learner: dict[str, Any], data: str, seed: int, log: Any) -> Job:
    """Samples, the FiLM CNN and its loss (actions + auxiliary pose, or with ``learner.query=entity`` an entity's
    pose alone) for :func:`learning.train.fit`."""
    import torch

    from learning.lerobot import open_dataset
    from learning.samples import build_samples, chunk_labels
    from learning.vision_model import VisionActorNet

    if str(learner.get("conditioning", "subgoal")) != "subgoal":
        raise ConfigError("learner.conditioning", f"{learner.get('conditioning')!r}: the vision actor is conditioned on the subgoal only")
    query = str(learner.get("query") or "subgoal")
    if query not in ("subgoal", "entity"):
        raise ConfigError(
            "learner.query", f"{query!r} is not a query", hint="subgoal (an actor and its perception) or entity (a perception)"
        )
    t0 = time.perf_counter()
    ds = open_dataset(data)
    state_keys = list(ds.info.get("embodiedskills", {}).get("state_keys") or [])
    refuse_poses(ds, state_keys)
    cameras = cameras_of(ds, learner)
    box, margin = [int(v) for v in learner["crop"]], int(learner["shift"])
    vocab = vocabulary(ds, recorded_entities(ds) if query == "entity" else ())
    s = build_samples(ds, state_keys, vocab)  # no pose columns: the entity slots stay empty
    train_eps, eval_eps = split_episodes(ds, learner, seed)
    if query == "entity":
        names, ent_aux, ent_found = entity_targets(ds)
        if not names:
            raise ConfigError(
                str(ds.root / "meta" / "info.json"),
                "features: no true pose recorded (privileged.*/position)",
                hint="collect with env.vision=true",
            )
        aux_dim = V.AUX_DIM
        ent_ids = np.stack([vocab.ids(n, 8) for n in names])
    else:
        aux_dim = V.AUX_DIM + (V.TARGET_DIM if learner.get("target") else 0)
        aux, found = aux_of(ds)
        aux, masks = aux[:, :aux_dim], aux_mask(found, aux_dim)
    stride = int(1 if learner.get("frame_stride") is None else learner["frame_stride"])
    if stride < 1:
        raise ConfigError("learner.frame_stride", f"{stride}: must be 1 (every frame) or more")
    start = np.asarray(ds.episodes.column("dataset_from_index").to_pylist())
    train_rows = strided(s.rows(train_eps), s.episode, start, stride)
    eval_rows = strided(s.rows(eval_eps), s.episode, start, stride)
    first = int(1 if learner.get("memory_frames") is None else learner["memory_frames"])
    if first < 1:
        raise ConfigError("learner.memory_frames", f"{first}: must be 1 (the first frame) or more")
    memory = [n for n in ds.info.get("embodiedskills", {}).get("memory") or [] if n in names] if query == "entity" else []
    mem_at = np.asarray([names.index(n) for n in memory], dtype=np.int64)  # the memory names' entity indices
    if len(mem_at):  # their first frames, whatever the stride
        shown = remembered_frames(ent_found, mem_at, s.episode, start, first)
        train_rows, eval_rows = (
            np.union1d(r, np.intersect1d(s.rows(e), shown)) for r, e in ((train_rows, train_eps), (eval_rows, eval_eps))
        )
    used = np.concatenate([train_rows, eval_rows])
    slot = np.full(len(s.feats), -1, dtype=np.int64)  # dataset row -> its decoded image
    slot[used] = np.arange(len(used))
    images = decode_images(ds, cameras, used, s.episode, start, box, margin)
    log(
        f"samples: {len(used)} of {len(s.feats)} frames (stride {stride}), {images.shape[1:]} images "
        f"({images.nbytes / 2**20:.0f} MiB), {time.perf_counter() - t0:.1f}s"
    )
    f_mean, f_std = s.feats[train_rows].mean(0), np.maximum(s.feats[train_rows].std(0), 1e-3)
    a_mean, a_std = s.actions[train_rows].mean(0), np.maximum(s.actions[train_rows].std(0), 1e-3)
    if query == "entity":
        kept = ent_found[train_rows].T.reshape(-1, 1).astype(np.float32)  # every (entity, training frame) with a true pose
        x_mean, x_std = masked_stats(ent_aux[:, train_rows].reshape(-1, aux_dim), np.repeat(kept, aux_dim, 1))
        ent_t = torch.from_numpy(((ent_aux - x_mean) / x_std).astype(np.float32))
        ent_ids_t = torch.from_numpy(ent_ids)
    else:
        x_mean, x_std = masked_stats(aux[train_rows], masks[train_rows])
        aux_t, aux_m = torch.from_numpy(((aux - x_mean) / x_std).astype(np.float32)), torch.from_numpy(masks)
    feats = ((s.feats - f_mean) / f_std).astype(np.float32)
    actions = ((s.actions - a_mean) / a_std).astype(np.float32)
    H, D = int(learner["chunk"]), actions.shape[1]
    torch.manual_seed(seed)
    dims = {k: int(learner[k]) for k in ("channels", "keypoints", "hidden", "text_dim")}
    net = VisionActorNet(len(cameras), feats.shape[1], len(vocab.tokens), D, H, **dims, aux_dim=aux_dim)
    config = {
        **base_config("vision", learner, ds, data, seed, vocab, train_eps, eval_eps),
        "action_dim": D,
        "feat_dim": int(feats.shape[1]),
        "cameras": [c[len(IMAGE_PREFIX) :] for c in cameras],
        "image_shape": list(ds.info["features"][cameras[0]]["shape"]),
        "crop": box,
        **dims,
        "aux_weight": float(learner["aux_weight"]),
        "aux_dim": aux_dim,
        "query": query,
        **({"entities": names, "memory": memory, "memory_frames": first} if query == "entity" else {}),
        "train_frames": len(train_rows),
    }
    images_t, feats_t = torch.from_numpy(images), torch.from_numpy(feats)
    sub_t, task_t = torch.from_numpy(s.subgoal_ids), torch.from_numpy(s.task_ids)
    h, w = box[2], box[3]
    shift_rng = np.random.default_rng(seed + 2)
    ask_rng = np.random.default_rng(seed + 5)

    def batch_images(rows: np.ndarray, train: bool) -> torch.Tensor:
        at = slot[rows]
        if not train or margin == 0:
            return images_t[torch.from_numpy(at), :, margin : margin + h, margin : margin + w]
        dy, dx = shift_rng.integers(0, 2 * margin + 1, size=(2, len(rows)))  # random shift (DrQ-style)
        return torch.stack([images_t[r, :, y : y + h, x : x + w] for r, y, x in zip(at.tolist(), dy.tolist(), dx.tolist())])

    def forward(rows: np.ndarray, train: bool, text: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        r = torch.from_numpy(rows)
        return net(batch_images(rows, train), feats_t[r], sub_t[r] if text is None else text, task_t[r])

    def asked(rows: np.ndarray, train: bool) -> np.ndarray:
        """The entity each frame is asked about: one it recorded a true pose for (at random in training; in
        evaluation, the frame index picks one, so each evaluation asks the same questions)."""
        have = ent_found[rows]
        if train:
            pick = np.argmax(ask_rng.random(have.shape) * have, axis=1)
            if len(mem_at):  # a frame that shows a memory name is asked about it: few frames do
                mem = have[:, mem_at]
                pick = np.where(mem.any(1), mem_at[np.argmax(ask_rng.random(mem.shape) * mem, axis=1)], pick)
            return pick
        rank = rows % np.maximum(have.sum(1), 1)
        return np.argmax(np.cumsum(have, axis=1) > rank[:, None], axis=1)

    def loss_on(rows: np.ndarray, train: bool) -> torch.Tensor:
        if query == "entity":
            e = asked(rows, train)
            _, pred_aux = forward(rows, train, ent_ids_t[torch.from_numpy(e)])
            m = torch.from_numpy(ent_found[rows, e].astype(np.float32))[:, None]
            truth = ent_t[torch.from_numpy(e), torch.from_numpy(rows)]
            return ((pred_aux - truth).abs() * m).sum() / (m.sum() * aux_dim).clamp(min=1.0)
        labels, mask = chunk_labels(actions, s.segment_end, rows, H)
        pred, pred_aux = forward(rows, train)
        r = torch.from_numpy(rows)
        m = aux_m[r]
        aux_loss = ((pred_aux - aux_t[r]).abs() * m).sum() / m.sum().clamp(min=1.0)
        return masked_l1(pred, labels, mask) + float(learner["aux_weight"]) * aux_loss

    def errors(est: np.ndarray, truth: np.ndarray) -> dict[str, float]:
        xy = np.linalg.norm(est[:, :2] - truth[:, :2], axis=1)
        dyaw = np.abs(np.angle(np.exp(1j * (np.arctan2(est[:, 3], est[:, 4]) - np.arctan2(truth[:, 3], truth[:, 4]))))) / 2
        return {"aux_xy_mm_median": float(1000 * np.median(xy)), "aux_yaw_deg_median": float(np.degrees(np.median(dyaw)))}

    def eval_metrics(rows: np.ndarray) -> dict[str, float]:
        if query == "entity":
            out = {}
            for e, name in enumerate(names):  # every entity each frame recorded: how well a query for it is answered
                r = rows[ent_found[rows, e]]
                if len(r):
                    est = forward(r, False, ent_ids_t[e].expand(len(r), -1))[1].numpy() * x_std + x_mean
                    out[f"aux_xy_mm_median.{name}"] = errors(est, ent_aux[e, r])["aux_xy_mm_median"]
            e = asked(rows, False)
            keep = ent_found[rows, e]
            if keep.any():
                est = forward(rows[keep], False, ent_ids_t[torch.from_numpy(e[keep])])[1].numpy() * x_std + x_mean
                out.update(errors(est, ent_aux[e[keep], rows[keep]]))
            return out
        rows = rows[masks[rows].max(1) > 0]
        if len(rows) == 0:
            return {}
        est = forward(rows, False)[1].numpy() * x_std + x_mean
        out = {}
        o = rows[found[rows, 0] > 0]
        if len(o):
            out = errors(est[found[rows, 0] > 0], aux[o])
        t = found[rows, 1] > 0
        if aux_dim > V.AUX_DIM and t.any():
            out["aux_target_xy_mm_median"] = float(
                1000 * np.median(np.linalg.norm(est[t, V.AUX_DIM : V.AUX_DIM + 2] - aux[rows[t], V.AUX_DIM : V.AUX_DIM + 2], axis=1))
            )
        return out

    norm = {
        "norm.f_mean": f_mean,
        "norm.f_std": f_std,
        "norm.a_mean": a_mean,
        "norm.a_std": a_std,
        "norm.x_mean": x_mean,
        "norm.x_std": x_std,
    }
    resume_keys = ("feat_dim", "vocab", "dataset", "crop", "cameras", "query")
    return Job(
        net, loss_on, train_rows, eval_rows, config, norm, resume_keys, eval_metrics, train_tasks=row_tasks(ds, s.episode[train_rows])
    )
