"""Deterministic test doubles shipped with the library (no simulator needed).

- :class:`ToyEnv` — a small 2-D pick-and-place world (point gripper, discs, goal regions) implementing
  :class:`~engine.runtime.components.EnvAdapter`, with :class:`ToyExpert` (actor) and :class:`ToyOracle` (verifier).
- :class:`QueueVerifier` — returns a queue of verdicts (py_trees' ``StatusQueue`` idea).
- skills ``noop`` (writes its declared outputs; acts with zero chunks if physical) and ``scripted``
  (follows ``params.script``: ``ok``, ``fail:CODE``, ``infra:CODE``, ``route:NAME``, ``raise``).
- :class:`~policies.schedulers.ReplayScheduler` replays decisions.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from pydantic import BaseModel, ConfigDict, Field

from engine.errors import ConfigError, InfraFailure, SkillFailure, did_you_mean
from engine.lazy import np
from engine.registry import ENVS, SKILLS, VERIFIERS
from engine.runtime.skill_context import SkillContext, SkillResult
from engine.types import ActionSpec, ActRequest, Observation, Subgoal, Verdict, VerifyRequest

DT = 0.05  # distance per step at full speed
GRASP_RADIUS = 0.03


class ToyRegion(BaseModel):
    """An axis-aligned goal region."""

    model_config = ConfigDict(extra="forbid")
    center: tuple[float, float]
    half: tuple[float, float] = (0.08, 0.08)


class ToyTaskSpec(BaseModel):
    """A toy task: objects (fixed or randomized start), regions, success, plan."""

    model_config = ConfigDict(extra="forbid")
    name: str
    instruction: str
    plan: list[str]
    objects: dict[str, tuple[float, float]]
    jitter: float = Field(0.1, ge=0, description="uniform start noise per seed")
    regions: dict[str, ToyRegion] = {}
    success: dict[str, str] = Field(description="object -> region it must end in")
    max_steps: int = Field(200, gt=0)


def validate_toy_task(data: Mapping[str, Any]) -> ToyTaskSpec:
    """Validate a toy task dict; cross-references are checked with did-you-mean hints."""
    from engine.app.config import validate_model

    spec = validate_model(ToyTaskSpec, dict(data), "task")
    names = set(spec.objects) | set(spec.regions)
    for obj, region in spec.success.items():
        for path, name, pool in ((f"task.success.{obj}", obj, spec.objects), (f"task.success.{obj}", region, spec.regions)):
            if name not in pool:
                raise ConfigError(
                    path,
                    f"unknown name '{name}'",
                    value=name,
                    hint=did_you_mean(name, pool) or f"declare it in task.{'objects' if pool is spec.objects else 'regions'}",
                )
    for i, text in enumerate(spec.plan):
        for arg in Subgoal.parse(text).args:
            if arg not in names:
                raise ConfigError(
                    f"task.plan[{i}]", f"subgoal '{text}' names '{arg}', which the scene lacks", value=arg, hint=did_you_mean(arg, names)
                )
    return spec


@dataclass
class ToyWorld:
    """Privileged state of the toy world."""

    gripper: np.ndarray
    closure: float
    held: str | None
    objects: dict[str, np.ndarray]
    regions: dict[str, ToyRegion] = field(default_factory=dict)

    def in_region(self, obj: str, region: str) -> bool:
        """Whether ``obj``'s centre lies in ``region``."""
        r = self.regions[region]
        return bool(np.all(np.abs(self.objects[obj] - np.asarray(r.center)) <= np.asarray(r.half)))


class ToyEnv:
    """A deterministic 2-D pick-and-place world. Action: (vx, vy, grip) in [-1, 1]; grip > 0 closes."""

    def __init__(self, task: ToyTaskSpec) -> None:
        self.task = task
        self.task_name = task.name
        self.instruction = task.instruction
        self.plan_template = tuple(task.plan)
        self.max_steps = task.max_steps
        self.action_spec = ActionSpec((3,), -np.ones(3), np.ones(3), names=("vx", "vy", "grip"), action_type="planar_velocity")
        self._steps = 0
        self.reset(0)

    @property
    def steps(self) -> int:
        """Steps since reset."""
        return self._steps

    def reset(self, seed: int) -> None:
        """Place objects with seeded jitter; gripper at the origin, open."""
        rng = np.random.default_rng(seed)
        j = self.task.jitter
        self._objects = {n: np.asarray(p, float) + rng.uniform(-j, j, 2) for n, p in self.task.objects.items()}
        self._gripper = np.zeros(2)
        self._closure = 0.0
        self._held: str | None = None
        self._steps = 0

    def step(self, action: np.ndarray) -> None:
        """Move, open or close; attach the nearest object when closing on it."""
        a = np.asarray(action, float)
        if not np.isfinite(a).all():
            raise InfraFailure("physics_diverged", "non-finite action reached the toy world")
        self._gripper = self._gripper + np.clip(a[:2], -1, 1) * DT
        self._closure = float(np.clip(self._closure + 0.25 * np.clip(a[2], -1, 1), 0, 1))
        if self._held is not None:
            if self._closure < 0.5:
                self._held = None
            else:
                self._objects[self._held] = self._gripper.copy()
        elif self._closure >= 0.9:
            near = [n for n, p in self._objects.items() if np.linalg.norm(p - self._gripper) <= GRASP_RADIUS]
            self._held = near[0] if near else None
        self._steps += 1

    def observe(self) -> Observation:
        """Gripper position and closure, every object's position, stamped with the env step."""
        obs = {"gripper/position": self._gripper.copy(), "gripper/closure": np.array([self._closure])}
        obs.update({f"{n}/position": p.copy() for n, p in self._objects.items()})
        return Observation(self._steps, obs)

    def world(self) -> ToyWorld:
        """A snapshot of the privileged state."""
        return ToyWorld(
            self._gripper.copy(), self._closure, self._held, {n: p.copy() for n, p in self._objects.items()}, dict(self.task.regions)
        )

    def entities(self) -> dict[str, str]:
        """Objects are props, regions are regions."""
        return {**dict.fromkeys(self.task.objects, "prop"), **dict.fromkeys(self.task.regions, "region")}

    def evaluate(self) -> bool:
        """Every object of ``success`` rests (not held) in its region."""
        w = self.world()
        return all(w.held != o and w.in_region(o, r) for o, r in self.task.success.items())

    def perturb(self, kind: str, **params: Any) -> str:
        """Fault injection: ``drop_held`` releases the held object; ``push`` moves one by ``delta``."""
        if kind == "drop_held":
            dropped, self._held, self._closure = self._held, None, 0.0
            return f"dropped {dropped}" if dropped else "nothing held"
        if kind == "push":
            name = params.get("object") or next(iter(self._objects))
            self._objects[name] = self._objects[name] + np.asarray(params.get("delta", (0.1, 0.0)), float)[:2]
            return f"pushed {name}"
        raise ValueError(f"toy world cannot perturb '{kind}'")

    def close(self) -> None:
        """Nothing to release."""

    def make_expert(self, horizon: int) -> ToyExpert:
        """This world's scripted expert (``actor=expert`` on the toy world)."""
        return ToyExpert(horizon)

    def make_oracle(self, **params: Any) -> ToyOracle:
        """This world's oracle verifier (``verifier=oracle`` on the toy world)."""
        return ToyOracle()


def _target(world: ToyWorld, sg: Subgoal) -> tuple[np.ndarray, float]:
    """Where the gripper should go for a subgoal, and the grip command."""
    obj = world.objects.get(sg.object or "", world.gripper)
    if sg.verb in ("approach", "grasp"):
        return obj, (1.0 if sg.verb == "grasp" else -1.0)
    if sg.verb == "carry" and sg.target in world.regions:
        return np.asarray(world.regions[sg.target].center, float), 1.0
    if sg.verb == "release":
        return world.gripper, -1.0
    if sg.verb == "retreat":
        return world.gripper + np.array([0.0, 0.15]), -1.0
    return world.gripper, 0.0


class ToyExpert:
    """Open-loop chunks that are exact in the toy world's kinematics."""

    needs_world = True

    def __init__(self, horizon: int = 8) -> None:
        self.horizon = horizon

    def available(self) -> bool:
        """Always available."""
        return True

    def act(self, request: ActRequest) -> np.ndarray:
        """H actions moving straight to the subgoal's target at up to full speed."""
        world: ToyWorld = request.world
        sg = request.subgoal or _infer_subgoal(world, request.plan)
        target, grip = _target(world, sg)
        pos = world.gripper.copy()
        out = np.zeros((request.horizon, 3))
        for i in range(request.horizon):
            v = np.clip((target - pos) / DT, -1, 1)
            pos = pos + v * DT
            out[i] = (v[0], v[1], grip)
        return out


def _infer_subgoal(world: ToyWorld, plan: Sequence[Subgoal]) -> Subgoal:
    """Task-level conditioning: guess the stage from the state (the toy expert can; a learned actor cannot)."""
    for sg in plan:
        if sg.verb == "carry" and world.held == sg.object and sg.target in world.regions and not world.in_region(sg.object, sg.target):
            return sg
    for sg in plan:
        if sg.verb == "approach" and world.held is None and sg.object in world.objects:
            return Subgoal.parse(f"grasp {sg.object}")
    return Subgoal.parse("release")


class ToyOracle:
    """Subgoal completion from the toy world's state; detects dropped objects."""

    needs_world = True

    def verify(self, request: VerifyRequest) -> Verdict:
        """advance/finish when done, recover on a drop, continue otherwise."""
        w: ToyWorld = request.world
        sg = request.subgoal
        obj = w.objects.get(sg.object or "")
        done = {
            "approach": obj is not None and np.linalg.norm(obj - w.gripper) <= GRASP_RADIUS,
            "grasp": w.held == sg.object,
            "carry": sg.target in w.regions and w.held == sg.object and w.in_region(sg.object, sg.target),
            "release": w.held is None and w.closure < 0.5,
            "retreat": obj is None or np.linalg.norm(obj - w.gripper) > 0.1,
        }.get(sg.verb, True)
        if sg.verb == "carry" and w.held != sg.object:
            return Verdict("recover", failure="object_dropped", evidence={"object": sg.object})
        if done:
            last = request.subgoal_index >= len(request.plan) - 1
            return Verdict("finish" if last else "advance", done=True)
        return Verdict("continue")


class QueueVerifier:
    """Returns queued verdicts in order (strings are routes), then ``default``."""

    needs_world = False

    def __init__(self, verdicts: Sequence[Verdict | str], default: str = "advance") -> None:
        self.verdicts = [v if isinstance(v, Verdict) else Verdict(v, done=v in ("advance", "finish")) for v in verdicts]
        self.default = default
        self._i = 0

    def reset(self, seed: int) -> None:
        """Back to the head of the queue."""
        self._i = 0

    def verify(self, request: VerifyRequest) -> Verdict:
        """The next queued verdict."""
        if self._i < len(self.verdicts):
            self._i += 1
            return self.verdicts[self._i - 1]
        return Verdict(self.default, done=self.default in ("advance", "finish"))


class _NoopParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    horizon: int = Field(1, ge=1, description="length of the zero chunk a physical no-op acts with")


class _ScriptParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    script: list[str] = Field(["ok"], description="one entry per call, cycling: ok, fail:CODE, infra:CODE, route:NAME, raise")


@SKILLS.register("noop", params=_NoopParams)
def noop(ctx: SkillContext) -> None:
    """Write every declared output with a placeholder; a physical skill first acts with a zero chunk."""
    value: Any = {"by": ctx.skill.name, "loop_step": ctx.step}
    if ctx.skill.physical:
        horizon = int(ctx.params["horizon"])
        request = ctx.request(instruction="", subgoal=None, observation={}, horizon=horizon)
        value = ctx.act(np.zeros((horizon, *ctx.env.action_spec.shape)), request)
    for kind in ctx.skill.post:
        if kind != ctx.skill.chunk_artifact:
            ctx.write(kind, value)


@SKILLS.register("scripted", params=_ScriptParams)
def scripted(ctx: SkillContext) -> SkillResult | None:
    """Follow ``params.script`` (one entry per call, cycling): ok, fail:CODE, infra:CODE, route:NAME, raise."""
    script = list(ctx.params["script"])
    calls = ctx._state.skill_calls[ctx.skill.name]
    entry = str(script[(calls - 1) % len(script)])
    verb, _, arg = entry.partition(":")
    if verb == "fail":
        raise SkillFailure(arg or "scripted_failure", "scripted failure")
    if verb == "infra":
        raise InfraFailure(arg or "scripted_infra", "scripted infrastructure failure")
    if verb == "raise":
        raise RuntimeError("scripted crash")
    for kind in ctx.skill.post:
        ctx.write(kind, {"by": ctx.skill.name, "loop_step": ctx.step})
    return SkillResult(route=arg) if verb == "route" else None


# ---------------------------------------------------------------- registrations of the toy world


class _ToyEnvParams(BaseModel):
    model_config = ConfigDict(extra="forbid")


class _QueueParams(BaseModel):
    model_config = ConfigDict(extra="forbid")
    verdicts: list[str] = []
    default: str = "advance"


@ENVS.register("toy", params=_ToyEnvParams, validate_task=validate_toy_task, perturbations=("drop_held", "push"))
def make_toy_env(params: _ToyEnvParams, task: ToyTaskSpec) -> ToyEnv:
    """The toy 2-D world."""
    return ToyEnv(task)


@VERIFIERS.register("queue", params=_QueueParams)
def make_queue_verifier(params: _QueueParams, env: Any) -> QueueVerifier:
    """Verdicts from a fixed queue."""
    return QueueVerifier(params.verdicts, params.default)
