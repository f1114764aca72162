"""The vision policy (``learner=vision_policy``): a pose estimated from pixels, read by the features actor's head.

Two stages, each trained on what it is given when deployed:

1. *perception*: a ``learner=vision_actor`` checkpoint. Its auxiliary head estimates the subgoal object's pose (world
   position, grasp-axis yaw) from the camera image alone, its feature maps FiLM-conditioned on the subgoal's words;
   trained with ``learner.target``, also the position of the subgoal's target (a zone, the box to stack on). A
   perception trained with ``learner.query=entity`` is asked twice instead, with the object's name and then the
   target's, and answers each with that entity's pose.
2. *policy*: the features actor's network (:class:`learning.model.ActorNet`) over :func:`learning.features.encode` of
   the proprioception with that estimate in the object's slot, and the target's in the target slot (as a body with
   yaw 0, whether it is a body or a region: its extent is not estimated; no velocity: one frame shows none). It is trained on
   the frozen perception's estimates of the training frames, with noise added (``learner.pose_noise``,
   ``learner.yaw_noise``; a share ``learner.outlier_fraction`` of the rows gets ``learner.outlier_noise``) so that
   it tolerates the larger errors of frames it has not seen: in closed loop, a lifted brick leaves the views the
   perception was trained on and its estimate drifts by centimetres. With ``learner.waypoint=K`` the head also
   predicts the hand goal (:mod:`learning.goal`) relative to the estimate (each noisy copy's label relative to its own;
   with ``learner.goal_frame=object``, on carry and lower, relative to the target's estimate minus the held object's),
   and the arm follows it on the goal verbs, as the features actor's does.

The deployed actor's inputs are those of any vision actor: camera image(s), proprioception, subgoal text, its index
and chunks spent, task name (:func:`learning.vision.check_inputs` refuses anything else). The pose estimate never
leaves the actor. The checkpoint is self-contained: the perception's weights travel in it (``perception.*``).

*Memory*: a name no later frame shows (``cued_zone``, the zone a cue lit for a few steps; ``box_start``, where the box
was; the dataset's ``memory`` names, :mod:`skills.memory`) is asked of an entity-query perception once, on the
episode's first request, and that estimate is kept for the episode (:meth:`VisionPolicyActor.reset` forgets it). The
head is trained on the same: each episode's estimate of such a name is the perception's answer on its first frame.
"""

from __future__ import annotations

import time
from collections.abc import Collection
from pathlib import Path
from typing import Any

import numpy as np

from engine import ConfigError, InfraFailure
from learning import features as F
from learning import vision as V
from learning.actor import LearnedActor, actor_net, load_weights
from learning.goal import GOAL_DIM, goal_frame
from learning.goal import VERSION as GOAL_VERSION
from learning.lerobot import FEATURE_PREFIX, IMAGE_PREFIX
from learning.train import Job, base_config, goal_l1, goal_targets, masked_l1, row_tasks, split_episodes, vocabulary

PREFIX = "perception."


class Perception:
    """A vision actor's auxiliary head, used as a pose estimator: pixels (+ the subgoal's words) → object pose."""

    def __init__(self, net: Any, config: dict[str, Any], norm: dict[str, np.ndarray], digest: str = "") -> None:
        self.net, self.config, self.norm = net, config, norm
        self.digest = digest  # of its weights and config (:func:`learning.estimate_cache.digest_of`)
        self.vocab = F.Vocab(config["vocab"][2:])
        self.state_keys = list(config["state_keys"])
        self.cameras = list(config["cameras"])
        self.crop = [int(v) for v in config["crop"]]
        self.query = str(config.get("query") or "subgoal")  # entity: asked about one entity at a time, by its name
        self.target = self.query == "entity" or int(config.get("aux_dim", V.AUX_DIM)) > V.AUX_DIM  # it estimates the target too

    @classmethod
    def from_tensors(cls, tensors: dict[str, Any], config: dict[str, Any], where: Path) -> Perception:
        """Build the vision net of ``config`` from ``tensors`` (``net.*`` and ``norm.*`` keys)."""
        from learning.estimate_cache import digest_of
        from learning.vision_actor import vision_net

        if config.get("kind") != "vision" or not float(config.get("aux_weight", 0)):
            raise ConfigError(str(where), "kind: the perception must be a vision_actor checkpoint trained with aux_weight > 0")
        net = vision_net(config)
        return cls(net, config, load_weights(net, tensors, where), digest_of(tensors, config))

    @classmethod
    def load(cls, path: str | Path) -> Perception:
        """A ``learner=vision_actor`` checkpoint dir."""
        from learning import checkpoint as ck

        if str(path) in ("", "None", "???"):
            raise ConfigError("learner.perception", "missing", hint="learner.perception=DIR/checkpoint of `esk train learner=vision_actor`")
        tensors, config = ck.load(path)
        return cls.from_tensors(tensors, config, Path(path))

    def estimate(
        self,
        images: np.ndarray,
        state: dict[str, np.ndarray],
        subgoals: list[str],
        tasks: list[str],
        subgoal_index: np.ndarray,
        chunks: np.ndarray,
        objects: list[str | None],
        targets: list[str | None],
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """(position (N, 3), yaw (N,)) of each frame's subgoal object from its cropped images (N, 3·cameras, h, w),
        and its target's position (N, 3) where the perception estimates one (else None). ``objects`` and ``targets``
        name them (:func:`learning.features.roles`): what an entity query asks about."""
        if self.query != "entity":
            est = self._ask(images, state, subgoals, tasks, subgoal_index, chunks)
            target = est[:, V.AUX_DIM : V.AUX_DIM + 3] if self.target else None
            return est[:, :3], np.arctan2(est[:, 3], est[:, 4]) / 2.0, target
        obj = self._ask(images, state, [o or "" for o in objects], tasks, subgoal_index, chunks)
        tpos = np.zeros((len(images), 3))
        have = np.flatnonzero([t is not None for t in targets])
        if len(have):
            ask = [str(targets[i]) for i in have]
            tpos[have] = self._ask(
                images[have], {k: v[have] for k, v in state.items()}, ask, [tasks[i] for i in have], subgoal_index[have], chunks[have]
            )[:, :3]
        return obj[:, :3], np.arctan2(obj[:, 3], obj[:, 4]) / 2.0, tpos

    def _ask(
        self,
        images: np.ndarray,
        state: dict[str, np.ndarray],
        texts: list[str],
        tasks: list[str],
        subgoal_index: np.ndarray,
        chunks: np.ndarray,
    ) -> np.ndarray:
        """The auxiliary head's answers (N, aux_dim), in metres and periodic yaw terms, for the images and texts."""
        import torch

        x = F.encode(state, self.state_keys, None, None, subgoal_index, chunks)
        x = ((x - self.norm["f_mean"]) / self.norm["f_std"]).astype(np.float32)
        sub = np.stack([self.vocab.ids(s, 8) for s in texts])
        task = np.stack([self.vocab.ids(t, 8) for t in tasks])
        with torch.no_grad():
            _, aux = self.net(torch.from_numpy(images), torch.from_numpy(x), torch.from_numpy(sub), torch.from_numpy(task))
        return (aux.numpy() * self.norm["x_std"] + self.norm["x_mean"]).astype(np.float64)


def readings(position: np.ndarray, yaw: np.ndarray) -> dict[str, np.ndarray]:
    """An object's slot readings from a pose: ``position`` and a z-axis ``orientation`` quaternion (w, x, y, z)."""
    yaw = np.asarray(yaw, dtype=np.float64).reshape(-1)
    quat = np.zeros((len(yaw), 4))
    quat[:, 0], quat[:, 3] = np.cos(yaw / 2), np.sin(yaw / 2)
    return {"position": np.asarray(position, dtype=np.float64).reshape(-1, 3), "orientation": quat}


def memory_names(perception: Perception, ds: Any) -> list[str]:
    """The dataset's memory names (``embodiedskills.memory``) the perception remembers from an episode's first
    frame: an entity-query perception, asked by name, remembers them all; any other, none."""
    return sorted(ds.info.get("embodiedskills", {}).get("memory") or []) if perception.query == "entity" else []


def remembered(
    perception: Perception,
    images: np.ndarray,
    state: dict[str, np.ndarray],
    names: Collection[str],
    tasks: Any,
    subgoal_index: np.ndarray,
    chunks: np.ndarray,
) -> dict[str, tuple[np.ndarray, float]]:
    """What an episode remembers of its memory ``names``: each one's (position (3,), yaw) as the perception answers
    it on one frame (``images`` (1, ...), the episode's first), asked by name."""
    out: dict[str, tuple[np.ndarray, float]] = {}
    for name in sorted(names):
        est = perception._ask(images, state, [name], list(tasks), subgoal_index, chunks)
        out[name] = (est[0, :3], float(np.arctan2(est[0, 3], est[0, 4]) / 2.0))
    return out


def estimate_dataset(
    perception: Perception,
    ds: Any,
    episodes: np.ndarray,
    log: Any,
    cache: str | Path | None = None,
    memory: Collection[str] = (),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The perception's estimates (object position, yaw, target position) for every frame of ``episodes`` (zeros
    elsewhere, and for the target where the perception estimates none), one episode decoded at a time; with
    ``cache`` (a dir, :mod:`learning.estimate_cache`), episodes estimated before are read from it instead. A
    ``memory`` name's estimate is its episode's first frame's, wherever the episode names it (:func:`remembered`)."""
    from learning.estimate_cache import EstimateCache
    from learning.samples import request_rows
    from learning.vision_train import episode_images, row_roles

    n = ds.frames.num_rows
    pos, yaw, tpos = np.zeros((n, 3)), np.zeros(n), np.zeros((n, 3))
    req = request_rows(ds)
    objects, targets = row_roles(req)
    state = {k: ds.column(FEATURE_PREFIX + k) for k in perception.state_keys}
    ep = ds.episodes.to_pydict()
    cams = [IMAGE_PREFIX + c for c in perception.cameras]
    store = EstimateCache(cache, perception.digest) if cache else None
    trajectory = {k: ds.column(k) for k in ("observation.state", "action")} if store else {}
    t0 = time.perf_counter()
    for i, e in enumerate(episodes.tolist()):
        lo, hi = ep["dataset_from_index"][e], ep["dataset_to_index"][e]
        task = ep["task_name"][e] if "task_name" in ep else None
        names = sorted(set(memory) & set(objects[lo:hi]) | set(memory) & set(targets[lo:hi]))
        key = store.episode_key(ds.info, task, lo, hi, trajectory, req["subgoal"], names) if store else ""
        kept = store.get(key, hi - lo) if store else None
        if kept is not None:
            pos[lo:hi], yaw[lo:hi], tpos[lo:hi] = kept
            continue
        images = episode_images(ds, cams, e, perception.crop, 0)
        first = [req[k][lo : lo + 1] for k in ("task", "subgoal_index", "chunks_on_subgoal")]
        kept_of = remembered(perception, images[:1], {k: v[lo : lo + 1] for k, v in state.items()}, names, *first)
        for a in range(lo, hi, 256):
            b = min(a + 256, hi)
            pos[a:b], yaw[a:b], t = perception.estimate(
                images[a - lo : b - lo],
                {k: v[a:b] for k, v in state.items()},
                req["subgoal"][a:b],
                req["task"][a:b],
                req["subgoal_index"][a:b],
                req["chunks_on_subgoal"][a:b],
                objects[a:b],
                targets[a:b],
            )
            if t is not None:
                tpos[a:b] = t
        for name, (p, y) in kept_of.items():  # a remembered name: its first frame's estimate, all episode long
            rows = lo + np.flatnonzero(np.asarray(objects[lo:hi], dtype=object) == name)
            pos[rows], yaw[rows] = p, y
            tpos[lo + np.flatnonzero(np.asarray(targets[lo:hi], dtype=object) == name)] = p
        if store:
            store.put(key, (pos[lo:hi], yaw[lo:hi], tpos[lo:hi]))
        if (i + 1) % 50 == 0:
            log(f"perception: {i + 1}/{len(episodes)} episodes estimated ({time.perf_counter() - t0:.0f}s)")
    if store:
        log(f"perception: {store.hits} of {len(episodes)} episodes read from the estimate cache {store.dir}")
    return pos, yaw, tpos


def check_dataset(ds: Any, perception: Perception, where: str) -> None:
    """The dataset has the perception's cameras at its image size (and, like any vision dataset, no pose)."""
    from learning.vision_train import refuse_poses

    refuse_poses(ds, list(ds.info.get("embodiedskills", {}).get("state_keys") or []))
    for c in perception.cameras:
        feature = ds.info["features"].get(IMAGE_PREFIX + c)
        if feature is None or list(feature["shape"]) != list(perception.config["image_shape"]):
            raise ConfigError(
                where,
                f"camera {c}: the dataset's {feature and feature['shape']} is not the perception's {perception.config['image_shape']}",
            )


def vision_policy_job(learner: dict[str, Any], data: str, seed: int, log: Any) -> Job:
    """Samples (features of the estimated pose, several noisy copies), the features head and its masked L1."""
    import torch

    from learning.lerobot import open_dataset
    from learning.model import ActorNet
    from learning.samples import build_samples, chunk_labels
    from learning.vision_train import aux_of

    if str(learner.get("conditioning", "subgoal")) != "subgoal":
        raise ConfigError("learner.conditioning", f"{learner.get('conditioning')!r}: the vision policy is conditioned on the subgoal only")
    perception = Perception.load(learner.get("perception") or "")
    ds = open_dataset(data)
    check_dataset(ds, perception, "learner.perception")
    state_keys = list(ds.info.get("embodiedskills", {}).get("state_keys") or [])
    vocab = vocabulary(ds)
    train_eps, eval_eps = split_episodes(ds, learner, seed)
    t0 = time.perf_counter()
    memory = memory_names(perception, ds)
    episodes = np.concatenate([train_eps, eval_eps])
    pos, yaw, tpos = estimate_dataset(perception, ds, episodes, log, learner.get("estimate_cache"), memory)
    truth, found = aux_of(ds)
    seen = found[:, 0]
    unseen = np.intersect1d(perception.config.get("eval_episodes", []), episodes)  # the perception's held-out
    rows = np.flatnonzero(np.isin(ds.frames.column("episode_index").to_numpy(), unseen))
    rows = rows[seen[rows] > 0]
    err_mm = float(1000 * np.median(np.linalg.norm(pos[rows, :2] - truth[rows, :2], axis=1))) if len(rows) else float("nan")
    log(
        f"perception: estimated {len(episodes)} episodes in {time.perf_counter() - t0:.0f}s; "
        f"xy error {err_mm:.1f} mm (median over the {len(unseen)} episodes the perception held out)"
    )
    rng = np.random.default_rng(seed + 3)
    copies = max(1, int(learner["noise_copies"]))
    feats_by_copy = []
    s = None
    for c in range(copies):  # copy 0 is the estimate itself; the others add noise, some of it large (outliers)
        p, y, t = pos.copy(), yaw.copy(), tpos.copy()
        if c:
            far = rng.random(len(p)) < float(learner["outlier_fraction"])
            sigma = np.where(far, float(learner["outlier_noise"]), float(learner["pose_noise"]))[:, None]
            p += rng.normal(0.0, 1.0, p.shape) * sigma
            y += rng.normal(0.0, float(learner["yaw_noise"]), y.shape) * np.where(far, 4.0, 1.0)
            t += rng.normal(0.0, 1.0, t.shape) * sigma
        target = readings(t, np.zeros(len(t))) if perception.target else None
        s = build_samples(ds, state_keys, vocab, object_readings=readings(p, y), target_readings=target)
        feats_by_copy.append(s.feats)
    assert s is not None
    train_rows = s.rows(train_eps)
    eval_rows = s.rows(eval_eps)
    f_mean, f_std = feats_by_copy[0][train_rows].mean(0), np.maximum(feats_by_copy[0][train_rows].std(0), 1e-3)
    a_mean, a_std = s.actions[train_rows].mean(0), np.maximum(s.actions[train_rows].std(0), 1e-3)
    feats_t = torch.from_numpy(np.stack([((f - f_mean) / f_std).astype(np.float32) for f in feats_by_copy]))
    actions = ((s.actions - a_mean) / a_std).astype(np.float32)
    H, D = int(learner["chunk"]), actions.shape[1]
    lookahead, frame = int(learner.get("waypoint") or 0), goal_frame(learner)
    goals = anchors = None
    if lookahead:  # each copy's goal is relative to its own estimate
        anchors = np.stack([F.anchor_offset(f, frame) for f in feats_by_copy])
        goals = goal_targets(ds, s.segment_end, train_rows, lambda rows: anchors[0, rows], lookahead)
    del feats_by_copy
    torch.manual_seed(seed)
    dims = {k: int(learner[k]) for k in ("hidden", "layers", "text_dim")}
    net = ActorNet(feats_t.shape[2], len(vocab.tokens), D, H, **dims, goal=GOAL_DIM if lookahead else 0)
    config = {
        **base_config("vision_policy", learner, ds, data, seed, vocab, train_eps, eval_eps),
        "action_dim": D,
        **dims,
        "feat_dim": int(feats_t.shape[2]),
        "cameras": perception.cameras,
        "image_shape": list(perception.config["image_shape"]),
        "perception": perception.config,
        "perception_xy_mm_median": err_mm,
        "memory": memory,
        "train_frames": len(train_rows),
        **({"waypoint": lookahead, "goal_version": GOAL_VERSION, "goal_frame": frame} if lookahead else {}),
    }
    sub_t, task_t = torch.from_numpy(s.subgoal_ids), torch.from_numpy(s.task_ids)
    pick = np.random.default_rng(seed + 4)

    def loss_on(rows: np.ndarray, train: bool) -> torch.Tensor:
        labels, mask = chunk_labels(actions, s.segment_end, rows, H)
        copy = pick.integers(0, copies, len(rows)) if train else np.zeros(len(rows), np.int64)
        r = torch.from_numpy(rows)
        chunk, goal = net.heads(feats_t[torch.from_numpy(copy), r], sub_t[r], task_t[r])
        loss = masked_l1(chunk, labels, mask)
        return loss if goals is None or anchors is None else loss + goal_l1(goal, goals, rows, anchors[copy, rows])

    norm: dict[str, Any] = {"norm.f_mean": f_mean, "norm.f_std": f_std, "norm.a_mean": a_mean, "norm.a_std": a_std}
    if goals is not None:
        norm.update({"norm.g_mean": goals.mean, "norm.g_std": goals.std})
    norm.update({f"{PREFIX}net.{k}": v.numpy() for k, v in perception.net.state_dict().items()})
    norm.update({f"{PREFIX}norm.{k}": v for k, v in perception.norm.items()})
    resume_keys = ("feat_dim", "vocab", "dataset", "perception", "waypoint", "goal_frame")
    return Job(net, loss_on, train_rows, eval_rows, config, norm, resume_keys, train_tasks=row_tasks(ds, s.episode[train_rows]))


class VisionPolicyActor(LearnedActor):
    """``act(request) -> (H, D)``: the perception's pose estimate in the object's slot, then the features head."""

    def __init__(self, net: Any, config: dict[str, Any], norm: dict[str, np.ndarray], horizon: int, perception: Perception) -> None:
        super().__init__(net, config, norm, horizon)
        self.perception = perception
        self.cameras = perception.cameras
        self.memory = set(config.get("memory") or [])  # names remembered from the episode's first request
        self._remembered: dict[str, tuple[np.ndarray, float]] | None = None

    def reset(self, seed: int) -> None:
        """A new episode (the loop calls this before its first request): forget what the last one remembered."""
        self._remembered = None

    @classmethod
    def from_checkpoint(cls, tensors: dict[str, Any], config: dict[str, Any], path: Path, *, horizon: int, env: Any) -> VisionPolicyActor:
        """Both stages from one checkpoint; refuse an env whose observations would carry object poses."""
        from learning.vision_actor import check_env

        if env is not None:
            check_env(env, config)
        where = path if path.is_dir() else path.parent
        inner = {k[len(PREFIX) :]: v for k, v in tensors.items() if k.startswith(PREFIX)}
        perception = Perception.from_tensors(inner, config["perception"], where)
        net = actor_net(config)
        return cls(net, config, load_weights(net, tensors, where), horizon, perception)

    @staticmethod
    def roles(request: Any) -> tuple[str, str | None, str | None]:
        """The request's text (its subgoal's, else the instruction) and the object and target the subgoal acts on."""
        text = request.subgoal.text if request.subgoal is not None else request.instruction
        obj, target = F.roles(text if request.subgoal is not None else None, [s.text for s in request.plan], request.subgoal_index)
        return text, obj, target

    def estimate(
        self, request: Any, roles: tuple[str, str | None, str | None] | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, dict[str, np.ndarray]]:
        """(position (1, 3), yaw (1,)) the perception sees for the subgoal's object, its target's position (1, 3) or
        None, and the request's proprioception (``roles``: :meth:`roles` of the request, if already known)."""
        obs = request.observation
        V.check_inputs(obs, self.state_keys, self.cameras, "actor.checkpoint")
        p = self.perception
        images = np.concatenate([V.crop(np.asarray(obs[c])[None], p.crop) for c in self.cameras], axis=1)
        text, obj, target = roles or self.roles(request)
        state = {k: np.asarray(obs[k])[None] for k in set(self.state_keys) | set(p.state_keys)}
        index, chunks = np.array([request.subgoal_index]), np.array([request.chunks_on_subgoal])
        try:
            if self._remembered is None:  # the episode's first request: what no later one will show
                names = self.memory & {a for sub in (*request.plan, request.subgoal) if sub is not None for a in sub.args}
                self._remembered = remembered(p, images, state, names, [request.task], index, chunks)
            pos, yaw, tpos = p.estimate(images, state, [text], [request.task], index, chunks, [obj], [target])
        except KeyError as e:
            raise InfraFailure("actor_unavailable", f"vision policy: {e}") from None
        if obj in self._remembered:
            pos, yaw = self._remembered[obj][0][None], np.array([self._remembered[obj][1]])
        if target in self._remembered:
            tpos = self._remembered[target][0][None]
        return pos, yaw, tpos, state

    def act(self, request: Any) -> np.ndarray:
        """A chunk of ``min(request.horizon, model chunk)`` actions, clipped to the action bounds."""
        t0 = time.perf_counter()
        text, obj, target = roles = self.roles(request)
        pos, yaw, tpos, seen = self.estimate(request, roles)
        if obj is not None:
            seen.update({f"{obj}/{k}": v for k, v in readings(pos, yaw).items()})
        if target is not None and tpos is not None:
            seen.update({f"{target}/{k}": v for k, v in readings(tpos, np.zeros(1)).items()})
        try:
            x = F.encode(seen, self.state_keys, obj, target, np.array([request.subgoal_index]), np.array([request.chunks_on_subgoal]))
        except KeyError as e:
            raise InfraFailure("actor_unavailable", f"vision policy: {e}") from None
        actions = self.chunk(request, x, self.vocab.ids(text, 8)[None], self.vocab.ids(request.task, 8)[None])
        self.seconds.append(time.perf_counter() - t0)
        return actions
