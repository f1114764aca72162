"""Interfaces of the components behind skills: environment adapter, actor, verifier, planner.

The loop talks to the world only through these protocols, so a dm_control task, the toy test world, a
learned actor or a remote policy server plug in without touching the loop. Everything here is plain
Python and numpy: no torch, no MuJoCo.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np

#: Words in a subgoal text that join arguments and carry no meaning of their own.
_FILLER = frozenset({"to", "on", "onto", "in", "into", "the", "a", "an", "from", "of", "above", "at", "over"})


@dataclass(frozen=True, slots=True)
class Subgoal:
    """One semantic step of a plan: ``"carry red_box to green_zone"`` → verb ``carry``, args ``(red_box, green_zone)``."""

    text: str
    verb: str
    args: tuple[str, ...] = ()

    @classmethod
    def parse(cls, text: str) -> Subgoal:
        """Parse ``VERB OBJECT [PREP TARGET]`` text; filler words (to, on, into, …) are dropped."""
        words = str(text).split()
        if not words:
            raise ValueError("a subgoal needs at least a verb")
        args = tuple(w for w in words[1:] if w.lower() not in _FILLER)
        return cls(text=" ".join(words), verb=words[0].lower(), args=args)

    @property
    def object(self) -> str | None:
        """The object the subgoal acts on, if any."""
        return self.args[0] if self.args else None

    @property
    def target(self) -> str | None:
        """The subgoal's destination (region, object or remembered place), if any."""
        return self.args[1] if len(self.args) > 1 else None


@dataclass(frozen=True)
class ActionSpec:
    """What one low-level action looks like: shape, dtype and per-dimension bounds."""

    shape: tuple[int, ...]
    minimum: np.ndarray
    maximum: np.ndarray
    dtype: str = "float64"
    names: tuple[str, ...] = ()
    action_type: str = "joint_velocity"

    @property
    def dim(self) -> int:
        """Number of scalars per action."""
        return int(np.prod(self.shape))


@dataclass(frozen=True)
class ActRequest:
    """What an actor sees when asked for a chunk (the Execute interface of the paper, eq. 7).

    ``subgoal`` is ``None`` when the actor is conditioned on the whole task only (the *no_subtask* ablation).
    ``world`` carries privileged simulator state and is only given to actors that declare they need it
    (scripted experts); learned and remote actors get ``None``.
    """

    instruction: str
    subgoal: Subgoal | None
    observation: Mapping[str, np.ndarray]
    horizon: int
    world: Any = None
    plan: tuple[Subgoal, ...] = ()
    #: Position of the active subgoal in ``plan`` (-1 when unknown) and chunks already spent on it.
    subgoal_index: int = -1
    chunks_on_subgoal: int = 0
    #: The env's action shape and bounds (a learned actor clips to them; ``R_act`` checks them anyway).
    action_spec: ActionSpec | None = None
    #: The task's name: what tells apart tasks whose subgoal texts are the same.
    task: str = ""
    #: Plan name -> the observation keys holding that entity's readings (``brick`` -> ``brick/position``, …);
    #: regions carry ``<name>/center`` and ``<name>/half``.
    entities: Mapping[str, tuple[str, ...]] = field(default_factory=dict)


@dataclass(frozen=True)
class VerifyRequest:
    """What a verifier sees: the active subgoal and evidence captured after the latest chunk."""

    instruction: str
    subgoal: Subgoal
    observation: Mapping[str, np.ndarray]
    chunks_on_subgoal: int
    plan: tuple[Subgoal, ...] = ()
    subgoal_index: int = 0
    world: Any = None


@dataclass(frozen=True)
class Verdict:
    """A verifier's judgement of the active subgoal and the route it implies.

    ``route`` is one of the loop's verifier routes (advance, continue, reobserve, replan, recover, finish);
    ``failure`` names what went wrong (e.g. ``object_dropped``) when the route is recover or replan.
    """

    route: str
    done: bool = False
    failure: str | None = None
    evidence: Mapping[str, Any] = field(default_factory=dict)


@runtime_checkable
class EnvAdapter(Protocol):
    """An environment the loop can act in. ``step`` is only ever called by the runtime, after ``R_act``."""

    task_name: str
    instruction: str
    plan_template: tuple[str, ...]
    action_spec: ActionSpec
    max_steps: int

    @property
    def steps(self) -> int:
        """Control steps taken since the last reset."""

    def reset(self, seed: int) -> None:
        """Start a new episode deterministically from ``seed``."""

    def observe(self) -> dict[str, np.ndarray]:
        """What the robot's sensors give now (features and camera images by name)."""

    def step(self, action: np.ndarray) -> None:
        """Apply one action; raise :class:`~engine.errors.InfraFailure` if the simulator breaks."""

    def world(self) -> Any:
        """Privileged simulator state for oracle components (never shown to learned ones)."""

    def entities(self) -> Mapping[str, str]:
        """Named things in the scene a plan may refer to, with their kind (``prop``, ``region``, …)."""

    def evaluate(self) -> bool:
        """The task's terminal evaluator: the only definition of success."""

    def close(self) -> None:
        """Release simulator resources."""


@runtime_checkable
class Actor(Protocol):
    """The low-level policy: maps an :class:`ActRequest` to an action chunk of shape ``(H, D)``."""

    needs_world: bool

    def act(self, request: ActRequest) -> np.ndarray:
        """Return a bounded action chunk for the request."""

    def available(self) -> bool:
        """Whether the actor can serve a request now (a remote server is up, weights are loaded)."""


@runtime_checkable
class Verifier(Protocol):
    """Judges the active subgoal from post-action evidence."""

    needs_world: bool

    def verify(self, request: VerifyRequest) -> Verdict:
        """Return the verdict for the active subgoal."""


@runtime_checkable
class Planner(Protocol):
    """Turns the instruction (and what was observed) into an ordered list of subgoals."""

    def plan(self, instruction: str, template: Sequence[str], observation: Mapping[str, np.ndarray]) -> list[Subgoal]:
        """Return the plan."""


@dataclass(frozen=True)
class Plan:
    """The ordered subgoals and their statuses (``pending``, ``done``, ``skipped``)."""

    subgoals: tuple[Subgoal, ...]
    status: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not self.status:
            object.__setattr__(self, "status", ("pending",) * len(self.subgoals))
        if len(self.status) != len(self.subgoals):
            raise ValueError("a plan needs one status per subgoal")

    @classmethod
    def from_texts(cls, texts: Sequence[str]) -> Plan:
        """A fresh plan from subgoal texts."""
        return cls(tuple(Subgoal.parse(t) for t in texts))

    def next_pending(self, after: int = -1) -> int | None:
        """Index of the first pending subgoal after ``after``, or None."""
        for i in range(after + 1, len(self.subgoals)):
            if self.status[i] == "pending":
                return i
        return None

    def with_status(self, index: int, status: str) -> Plan:
        """A copy with subgoal ``index`` set to ``status``."""
        st = list(self.status)
        st[index] = status
        return Plan(self.subgoals, tuple(st))

    def inserted(self, index: int, texts: Sequence[str]) -> Plan:
        """A copy with new pending subgoals inserted before ``index``."""
        new = tuple(Subgoal.parse(t) for t in texts)
        return Plan(self.subgoals[:index] + new + self.subgoals[index:], self.status[:index] + ("pending",) * len(new) + self.status[index:])

    def summary(self) -> dict[str, Any]:
        """Texts and statuses (the compact context shows the full plan)."""
        return {"subgoals": [s.text for s in self.subgoals], "status": list(self.status)}


@dataclass(frozen=True)
class ActiveSubgoal:
    """The subgoal being worked on, by its index in the plan."""

    index: int
    subgoal: Subgoal

    def summary(self) -> dict[str, Any]:
        """Index and text."""
        return {"index": self.index, "text": self.subgoal.text}


@dataclass(frozen=True)
class Observation:
    """A sensor reading stamped with the env step it was captured at (``R_act`` checks the stamp)."""

    step: int
    data: Mapping[str, np.ndarray]

    @property
    def images(self) -> dict[str, np.ndarray]:
        """Camera images (uint8 arrays with 3 dims)."""
        return {k: v for k, v in self.data.items() if isinstance(v, np.ndarray) and v.dtype == np.uint8 and v.ndim == 3}

    @property
    def features(self) -> dict[str, np.ndarray]:
        """Everything that is not an image."""
        images = self.images
        return {k: v for k, v in self.data.items() if k not in images}

    def summary(self) -> dict[str, Any]:
        """Step, feature count and image names (never the arrays)."""
        return {"step": self.step, "features": len(self.features), "images": sorted(self.images)}
