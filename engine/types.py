"""The value types of the loop: what artifacts hold and what components are given and return.

One module for all of them — plan, subgoal, observation, action chunk, execution report, readiness,
verification, recovery, failure — plus the requests and replies of the component interfaces. An artifact
kind declares its value type in the loop YAML by the name it has in :data:`VALUE_TYPES`
(``plan: {type: plan}``), and a write of another type is a contract violation.

No numpy at import time: ``esk check`` compiles loops (and looks these names up) without it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

#: Words in a subgoal text that join arguments and carry no meaning of their own.
_FILLER = frozenset({"to", "on", "onto", "in", "into", "the", "a", "an", "from", "of", "above", "at", "over"})


# ---------------------------------------------------------------- plan and subgoals


@dataclass(frozen=True, slots=True)
class Subgoal:
    """One semantic step of a plan: ``"carry red_box to green_zone"`` → verb ``carry``, args ``(red_box, green_zone)``."""

    text: str
    verb: str
    args: tuple[str, ...] = ()
    budget: int | None = None  # chunks the planner allows this subgoal (None: the loop's chunk budget)

    @classmethod
    def parse(cls, text: str, budget: int | None = None) -> Subgoal:
        """Parse ``VERB OBJECT [PREP TARGET]`` text; filler words (to, on, into, …) are dropped."""
        words = str(text).split()
        if not words:
            raise ValueError("a subgoal needs at least a verb")
        if budget is not None and budget < 1:
            raise ValueError(f"a subgoal's chunk budget must be at least 1, got {budget}")
        args = tuple(w for w in words[1:] if w.lower() not in _FILLER)
        return cls(text=" ".join(words), verb=words[0].lower(), args=args, budget=budget)

    @property
    def object(self) -> str | None:
        """The object the subgoal acts on, if any."""
        return self.args[0] if self.args else None

    @property
    def target(self) -> str | None:
        """The subgoal's destination (region, object or remembered place), if any."""
        return self.args[1] if len(self.args) > 1 else None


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
        return Plan(
            self.subgoals[:index] + new + self.subgoals[index:], self.status[:index] + ("pending",) * len(new) + self.status[index:]
        )

    @property
    def progress(self) -> tuple[int, int]:
        """(subgoals done, subgoals in all)."""
        return sum(s == "done" for s in self.status), len(self.status)

    def summary(self) -> dict[str, Any]:
        """Texts and statuses (the compact context shows the full plan), and chunk budgets when the planner set any."""
        out: dict[str, Any] = {"subgoals": [s.text for s in self.subgoals], "status": list(self.status)}
        if any(s.budget is not None for s in self.subgoals):
            out["budgets"] = [s.budget for s in self.subgoals]
        return out


@dataclass(frozen=True)
class ActiveSubgoal:
    """The subgoal being worked on, by its index in the plan."""

    index: int
    subgoal: Subgoal

    @property
    def budget(self) -> int | None:
        """The chunk budget the planner set for this subgoal (None: the loop's own)."""
        return self.subgoal.budget

    def summary(self) -> dict[str, Any]:
        """Index and text (and the planner's chunk budget, when it set one)."""
        out: dict[str, Any] = {"index": self.index, "text": self.subgoal.text}
        if self.subgoal.budget is not None:
            out["budget"] = self.subgoal.budget
        return out


# ---------------------------------------------------------------- sensing and acting


@dataclass(frozen=True)
class Observation:
    """A sensor reading stamped with the env step it was captured at (``R_act`` checks the stamp)."""

    step: int
    data: Mapping[str, np.ndarray]

    @property
    def images(self) -> dict[str, np.ndarray]:
        """Camera images (uint8 arrays with 3 dims)."""
        return {k: v for k, v in self.data.items() if getattr(v, "ndim", 0) == 3 and getattr(v, "dtype", None) == "uint8"}

    @property
    def features(self) -> dict[str, np.ndarray]:
        """Everything that is not an image."""
        images = self.images
        return {k: v for k, v in self.data.items() if k not in images}

    def summary(self) -> dict[str, Any]:
        """Step, feature count and image names (never the arrays)."""
        images = self.images
        return {"step": self.step, "features": len(self.data) - len(images), "images": sorted(images)}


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
        n = 1
        for s in self.shape:
            n *= int(s)
        return n


@dataclass(frozen=True)
class ActRequest:
    """What an actor sees when asked for a chunk (the Execute interface of the paper, eq. 7).

    ``subgoal`` is ``None`` when the actor is conditioned on the whole task only (the *no_subtask* ablation).
    ``world`` carries privileged simulator state and is only given to actors that declare they need it
    (scripted experts); learned and remote actors get ``None``.

    ``request_id`` and ``context`` (η: the artifact versions and capture stamps the request was built from)
    are filled in by the runtime; the chunk answering the request carries them, and ``R_act`` compares them
    with the store when the chunk is about to run — so a late, cached or mismatched reply never executes.
    """

    instruction: str
    subgoal: Subgoal | None
    observation: Mapping[str, np.ndarray]
    horizon: int
    world: Any = None
    plan: tuple[Subgoal, ...] = ()
    subgoal_index: int = 0
    chunks_on_subgoal: int = 0
    request_id: int = 0
    context: tuple[tuple[str, int, int | None], ...] = ()  # (kind, version, capture stamp or None)
    #: The env's action shape and bounds (a learned actor clips to them; ``R_act`` checks them anyway).
    action_spec: ActionSpec | None = None
    #: The task's name: what tells apart tasks whose subgoal texts are the same.
    task: str = ""
    #: Plan name -> the observation keys holding that entity's readings (``brick`` -> ``brick/position``, …);
    #: regions carry ``<name>/center`` and ``<name>/half``.
    entities: Mapping[str, tuple[str, ...]] = field(default_factory=dict)


@dataclass(frozen=True)
class ActReply:
    """An actor's answer: the actions and the id of the request they answer (a bare array answers the
    request it was returned for)."""

    actions: Any
    request_id: int
    info: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class ActionChunk:
    """``a_t = (τ, U, H, η)``: a bounded command sequence tied to the context of the request it answers."""

    actions: np.ndarray
    action_type: str
    context: tuple[tuple[str, int, int | None], ...]  # η: (kind, version, capture stamp) of the request
    request_id: int = 0
    answers: int = 0  # the request id the reply named

    @property
    def horizon(self) -> int:
        """H: the number of actions."""
        return int(self.actions.shape[0]) if self.actions.ndim >= 1 else 0

    def summary(self) -> dict[str, Any]:
        """Small JSON summary for context and traces."""
        return {"H": self.horizon, "type": self.action_type, "context": {k: v for k, v, _ in self.context}, "request": self.request_id}


@dataclass(frozen=True)
class ExecutionReport:
    """``e_t``: what happened when a chunk ran."""

    horizon: int
    executed: int
    env_steps: int
    truncated: bool
    seconds: float

    def summary(self) -> dict[str, Any]:
        """Compact form."""
        return {"H": self.horizon, "executed": self.executed, "env_steps": self.env_steps, "truncated": self.truncated}


# ---------------------------------------------------------------- judging


@dataclass(frozen=True)
class Readiness:
    """The preflight report: every check by name, and whether all passed."""

    passed: bool
    checks: dict[str, bool] = field(default_factory=dict)
    failed: str | None = None

    def summary(self) -> dict[str, object]:
        """Compact form."""
        return {"passed": self.passed, "failed": self.failed}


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


@dataclass(frozen=True)
class Verification:
    """The verifier's judgement of one subgoal after one chunk, as stored."""

    route: str
    done: bool
    subgoal_index: int
    chunks_on_subgoal: int
    subgoal: str = ""
    failure: str | None = None
    evidence: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """Compact form (the route is what the loop acts on)."""
        return {
            "route": self.route,
            "done": self.done,
            "subgoal": self.subgoal_index,
            "text": self.subgoal,
            "chunks": self.chunks_on_subgoal,
            "failure": self.failure,
        }


@dataclass(frozen=True, slots=True)
class Failure:
    """Explicit failure evidence: what failed, why, whose fault, and where the contract routes it."""

    step: int
    source: str  # the skill (or "verifier") that reported it
    phase: str
    code: str
    infra: bool
    route: str | None = None
    message: str = ""
    evidence: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {
            "step": self.step,
            "source": self.source,
            "phase": self.phase,
            "code": self.code,
            "infra": self.infra,
            "route": self.route,
            "message": self.message,
            "evidence": self.evidence,
        }


@dataclass(frozen=True)
class Recovery:
    """What recovery decided: the strategy, the failure it answers, and subgoals to insert."""

    strategy: str
    code: str
    insert: tuple[str, ...] = ()
    source: str = ""

    def summary(self) -> dict[str, object]:
        """Compact form."""
        return {"strategy": self.strategy, "code": self.code, "insert": list(self.insert)}


#: Value types an artifact kind may declare (``loop.artifacts.KIND.type``), by name. ``mapping`` is any
#: dict (grounding, world state); ``any`` opts out of the check.
VALUE_TYPES: dict[str, type | tuple[type, ...] | None] = {
    "plan": Plan,
    "subgoal": ActiveSubgoal,
    "observation": Observation,
    "action_chunk": ActionChunk,
    "execution_report": ExecutionReport,
    "readiness": Readiness,
    "verification": Verification,
    "failure": Failure,
    "recovery": Recovery,
    "mapping": dict,
    "any": None,
}
