"""Decisions a scheduler proposes, and the typed codes of blocked ones (paper §3.1, §3.4).

``d_t ∈ {RunSkill(k, q), AdvanceStage, FinishRun}``. A decision that fails its guard changes nothing and
is recorded as a :class:`Blocked` with a :class:`BlockCode` and the admissible set of that step.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum
from typing import Any


class DecisionKind(str, Enum):
    """The three control types."""

    run_skill = "run_skill"
    advance = "advance"
    finish = "finish"


class BlockCode(str, Enum):
    """Why a decision (or an action chunk) was blocked."""

    invalid_decision = "invalid_decision"  # not a decision at all
    unknown_skill = "unknown_skill"  # names no skill of the loop
    wrong_phase = "wrong_phase"  # stage(d_t) != z_t
    not_admissible = "not_admissible"  # k not in K_z
    missing_input = "missing_input"  # a read artifact does not exist
    stale_input = "stale_input"  # a read artifact exists but is stale
    prerequisite_unmet = "prerequisite_unmet"  # a declared predicate is false
    bad_payload = "bad_payload"  # payload does not match the schema
    budget_exhausted = "budget_exhausted"  # the skill's max_calls is spent
    exit_unmet = "exit_unmet"  # AdvanceStage without the phase's exit evidence
    no_successor = "no_successor"  # AdvanceStage from a phase left only by routes
    finish_not_allowed = "finish_not_allowed"  # FinishRun refused by the finish gate
    chunk_horizon = "chunk_horizon"  # not 0 < H <= H_max
    chunk_schema = "chunk_schema"  # shape/dtype/type differ from the actor's action schema
    chunk_stale = "chunk_stale"  # not tied to the current subgoal and observation
    chunk_nonfinite = "chunk_nonfinite"  # NaN or inf
    chunk_bounds = "chunk_bounds"  # outside the action bounds


@dataclass(frozen=True, slots=True)
class RunSkill:
    """Run skill ``skill`` with ``payload``; ``phase`` is the stage the proposer believes it is in."""

    skill: str
    payload: Mapping[str, Any] = field(default_factory=dict)
    phase: str | None = None
    kind = DecisionKind.run_skill

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        out: dict[str, Any] = {"kind": self.kind.value, "skill": self.skill}
        if self.payload:
            out["payload"] = dict(self.payload)
        if self.phase is not None:
            out["phase"] = self.phase
        return out

    def label(self) -> str:
        """Short human form, e.g. ``run:execute_chunk``."""
        return f"run:{self.skill}"


@dataclass(frozen=True, slots=True)
class AdvanceStage:
    """Move to the phase's successor; guarded by the phase's exit evidence."""

    kind = DecisionKind.advance

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {"kind": self.kind.value}

    def label(self) -> str:
        """Short human form."""
        return "advance"


@dataclass(frozen=True, slots=True)
class FinishRun:
    """End the episode; ``reason`` is free text for the trace."""

    reason: str = ""
    kind = DecisionKind.finish

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {"kind": self.kind.value, "reason": self.reason} if self.reason else {"kind": self.kind.value}

    def label(self) -> str:
        """Short human form."""
        return "finish"


Decision = RunSkill | AdvanceStage | FinishRun


def decision_from_dict(data: Mapping[str, Any]) -> Decision:
    """Parse the JSON form back (the inverse of ``to_dict``); raise ``ValueError`` if malformed."""
    kind = data.get("kind")
    if kind == DecisionKind.run_skill.value:
        skill = data.get("skill")
        if not isinstance(skill, str):
            raise ValueError("run_skill needs a 'skill' name")
        payload = data.get("payload") or {}
        if not isinstance(payload, Mapping):
            raise ValueError("payload must be a mapping")
        return RunSkill(skill, dict(payload), data.get("phase"))
    if kind == DecisionKind.advance.value:
        return AdvanceStage()
    if kind == DecisionKind.finish.value:
        return FinishRun(str(data.get("reason", "")))
    raise ValueError(f"unknown decision kind {kind!r}")


@dataclass(frozen=True, slots=True)
class Blocked:
    """A decision the runtime refused, with why, and what was admissible instead."""

    code: BlockCode
    detail: str = ""
    evidence: Mapping[str, Any] = field(default_factory=dict)
