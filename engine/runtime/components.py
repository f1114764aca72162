"""Interfaces of the components behind skills: environment adapter, actor, verifier, planner, scheduler.

The loop talks to the world only through these protocols, so a dm_control task, the toy test world, a
learned actor or a remote policy server plug in without touching the loop. The values they exchange live
in :mod:`engine.types`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

from engine.types import ActionSpec, ActReply, ActRequest, Observation, Subgoal, Verdict, VerifyRequest

if TYPE_CHECKING:
    import numpy as np

    from engine.runtime.decisions import Decision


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

    def observe(self) -> Observation:
        """Read the sensors from the current physics state, stamped with the current env step."""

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

    def act(self, request: ActRequest) -> np.ndarray | ActReply:
        """Return a bounded action chunk for the request (an :class:`ActReply` names the request it answers)."""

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


@runtime_checkable
class Scheduler(Protocol):
    """Proposes the next decision from the admissible set (a :class:`~engine.runtime.loop.DecisionView`)."""

    def propose(self, view: Any) -> Decision:
        """Return ``RunSkill``, ``AdvanceStage`` or ``FinishRun`` (anything else is blocked)."""
