"""The learned actor: a checkpoint of ``esk train`` behind the Actor protocol, with no privileged state.

It reads only the request: observation, subgoal text, index and chunks spent, task name and plan; it never
asks for ``world`` (``needs_world`` is false). Its chunks are clipped to the request's action bounds and then
pass ``R_act`` like any other actor's.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np

from engine import ConfigError, InfraFailure


class LearnedActor:
    """``act(request) -> (H, D)`` from a features-actor checkpoint (a vision checkpoint loads as a :class:`VisionActor`)."""

    needs_world = False

    def __init__(self, net: Any, config: dict[str, Any], norm: dict[str, np.ndarray], horizon: int) -> None:
        from learning import features as F

        self.net, self.config, self.norm = net, config, norm
        self.horizon = min(int(horizon), int(config["chunk"]))
        self.vocab = F.Vocab(config["vocab"][2:])
        self.state_keys = list(config["state_keys"])
        self.seconds: list[float] = []
        #: With ``waypoint`` (the hand goal, :mod:`learning.goal`), the arm follows the goal through this controller.
        self.controller: Any = None
        #: Per subgoal verb, what follows the goal (``arm``, ``fingers``); verbs not named act with the chunk.
        self.goal_verbs: dict[str, tuple[str, ...]] = {}

    @classmethod
    def load(
        cls, path: str | Path, *, horizon: int = 16, threads: int = 1, env: Any = None, goal_verbs: dict[str, list[str]] | None = None
    ) -> LearnedActor:
        """Load a checkpoint dir; a pickle, a torn pair or an action spec unlike ``env``'s is a one-line ConfigError."""
        import torch

        from learning import checkpoint as ck

        tensors, config = ck.load(path)
        if config.get("format") != "embodiedskills.learned_actor":
            raise ConfigError(str(Path(path) / ck.CONFIG), f"format: {config.get('format')!r} is not a learned-actor checkpoint")
        if env is not None and config.get("action_spec"):
            want, have = list(config["action_spec"]["shape"]), list(env.action_spec.shape)
            if want != have:
                raise ConfigError(
                    str(Path(path) / ck.CONFIG),
                    f"action_spec.shape: the checkpoint acts in {want}, the env in {have}",
                    hint="deploy it on the env it was trained on",
                )
        torch.set_num_threads(int(threads))
        if config.get("kind") == "vision":
            from learning.vision_actor import VisionActor

            return VisionActor.from_checkpoint(tensors, config, Path(path), horizon=horizon, env=env)  # type: ignore[return-value]
        if config.get("kind") == "vision_policy":
            from learning.vision_policy import VisionPolicyActor

            actor: LearnedActor = VisionPolicyActor.from_checkpoint(tensors, config, Path(path), horizon=horizon, env=env)
        else:
            net = actor_net(config)
            actor = cls(net, config, load_weights(net, tensors, Path(path)), horizon)
        if config.get("waypoint"):
            actor.follow_goals(Path(path) / ck.CONFIG, env, goal_verbs)
        return actor

    def follow_goals(self, where: Path, env: Any, goal_verbs: dict[str, list[str]] | None) -> None:
        """Drive the arm (and fingers) to the predicted hand goal on ``goal_verbs`` (null: :data:`learning.goal.GOAL_VERBS`)."""
        from learning.goal import GOAL_VERBS, VERSION, GoalController

        if self.config.get("goal_version") != VERSION:
            raise ConfigError(
                str(where),
                f"goal_version: {self.config.get('goal_version')!r}, this code reads hand goals of version {VERSION}",
                hint="retrain with esk train learner.waypoint=… (or deploy it with the commit that trained it)",
            )
        if env is None or not hasattr(env, "robot_model"):
            raise ConfigError(
                str(where),
                "waypoint: this actor drives the arm to a hand goal and needs the robot's kinematic model",
                hint="deploy it on a dm_control env",
            )
        self.controller = GoalController(env.robot_model())
        self.goal_verbs = GOAL_VERBS if goal_verbs is None else {k: tuple(v) for k, v in goal_verbs.items()}

    def available(self) -> bool:
        """Weights are loaded."""
        return True

    def features(self, request: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The model inputs for one request (the training code path, with a batch of one): normalized features,
        subgoal and task word ids."""
        raw, sub, task = self.raw_features(request)
        return self.normalized(raw), sub, task

    def normalized(self, raw: np.ndarray) -> np.ndarray:
        """Feature rows as the net reads them (the training set's mean and spread)."""
        return ((raw - self.norm["f_mean"]) / self.norm["f_std"]).astype(np.float32)

    def raw_features(self, request: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`features` before normalization."""
        from learning import features as F

        plan = [s.text for s in request.plan]
        if self.config.get("conditioning", "subgoal") == "task":  # trained without the subgoal: never use it
            text, (obj, target), index, chunks = request.instruction, F.task_roles(plan), -1, 0
        else:
            text = request.subgoal.text if request.subgoal is not None else request.instruction
            obj, target = F.roles(text if request.subgoal is not None else None, plan, request.subgoal_index)
            index, chunks = request.subgoal_index, request.chunks_on_subgoal
        obs = {
            k: np.asarray(v)[None]
            for k, v in request.observation.items()
            if not (np.asarray(v).dtype == np.uint8 and np.asarray(v).ndim == 3)
        }
        try:
            x = F.encode(obs, self.state_keys, obj, target, np.array([index]), np.array([chunks]))
        except KeyError as e:
            raise InfraFailure("actor_unavailable", f"learned actor: {e}") from None
        return x, self.vocab.ids(text, 8)[None], self.vocab.ids(request.task, 8)[None]

    def goal_parts(self, request: Any) -> tuple[str, ...]:
        """What follows the hand goal on this request: ``arm``, ``fingers``, both or neither (no goal head)."""
        if self.controller is None or request.subgoal is None:
            return ()
        return tuple(self.goal_verbs.get(request.subgoal.verb, ()))

    def act(self, request: Any) -> np.ndarray:
        """A chunk of ``min(request.horizon, model chunk)`` actions, clipped to the action bounds."""
        t0 = time.perf_counter()
        actions = self.chunk(request, *self.raw_features(request))
        self.seconds.append(time.perf_counter() - t0)
        return actions

    def chunk(self, request: Any, raw: np.ndarray, sub: np.ndarray, task: np.ndarray) -> np.ndarray:
        """The net's chunk for feature rows ``raw`` (not normalized); where the subgoal's verb follows the hand goal,
        the arm (and fingers) commands that take the hand there instead, anchored where ``raw`` says."""
        import torch

        with torch.no_grad():
            chunk, goal = self.net.heads(torch.from_numpy(self.normalized(raw)), torch.from_numpy(sub), torch.from_numpy(task))
        actions = to_chunk(chunk[0].numpy(), self.norm, request, self.horizon)
        parts = self.goal_parts(request)
        if not parts:
            return actions
        from learning.features import anchor_offset

        goal_now = goal[0].numpy() * self.norm["g_std"] + self.norm["g_mean"]
        anchor = anchor_offset(raw, self.config.get("goal_frame", "pinch"))[0]
        if "arm" in parts:
            actions[:, :6] = self.controller.arm_chunk(request.observation, goal_now, anchor, len(actions))
        if "fingers" in parts:
            actions[:, 6:] = self.controller.finger_chunk(request.observation, goal_now, len(actions))
        spec = request.action_spec
        return np.clip(actions, spec.minimum, spec.maximum) if spec is not None else actions


def actor_net(config: dict[str, Any]) -> Any:
    """The features network a checkpoint's config describes (weights not loaded)."""
    from learning.goal import GOAL_DIM
    from learning.model import ActorNet

    keys = ("hidden", "layers", "text_dim")
    goal = GOAL_DIM if config.get("waypoint") else 0
    return ActorNet(
        config["feat_dim"], len(config["vocab"]), config["action_dim"], config["chunk"], goal=goal, **{k: config[k] for k in keys}
    )


def load_weights(net: Any, tensors: dict[str, Any], path: Path) -> dict[str, np.ndarray]:
    """Put a checkpoint's ``net.*`` tensors into ``net`` (eval mode); return its ``norm.*`` arrays."""
    from learning import checkpoint as ck

    try:
        net.load_state_dict({k[len("net.") :]: v for k, v in tensors.items() if k.startswith("net.")})
    except RuntimeError as e:
        raise ConfigError(str(path / ck.MODEL), f"weights: do not fit the model in config.json ({str(e).splitlines()[0][:100]})") from None
    net.eval()
    return {k[len("norm.") :]: v.numpy() for k, v in tensors.items() if k.startswith("norm.")}


def to_chunk(y: np.ndarray, norm: dict[str, np.ndarray], request: Any, horizon: int) -> np.ndarray:
    """De-normalize a predicted chunk, cut it to the request's horizon and clip it to the action bounds."""
    actions = y * norm["a_std"] + norm["a_mean"]
    h = max(1, min(int(request.horizon or horizon), actions.shape[0]))
    actions = actions[:h].astype(np.float64)
    spec = request.action_spec
    return np.clip(actions, spec.minimum, spec.maximum) if spec is not None else actions
