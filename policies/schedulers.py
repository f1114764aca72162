"""Schedulers: the high-level policy ``π(d | C_t, z_t, A_t)``.

- ``rule``: deterministic — runs the phase's skills whose outputs are missing or stale (in declared order),
  advances when the exit evidence holds; verifier routes are applied by the runtime.
- ``random``: proposes any decision, valid or not, for fuzzing the guards.
- ``replay``: replays a fixed list of decisions (a test double), then finishes.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from typing import Any, Protocol

from pydantic import BaseModel, ConfigDict, Field

from engine.compile.compiled import CompiledLoop
from engine.registry import SCHEDULERS
from engine.runtime.decisions import AdvanceStage, Decision, FinishRun, RunSkill, decision_from_dict


class Scheduler(Protocol):
    """What the loop asks for a decision."""

    def reset(self, seed: int) -> None:
        """Start a new episode."""

    def propose(self, view: Any) -> Decision:
        """Choose ``d_t`` given a :class:`~engine.runtime.loop.DecisionView`."""


class _NoParams(BaseModel):
    model_config = ConfigDict(extra="forbid")


class RuleScheduler:
    """Run what is missing or stale, advance when done; finish when nothing else can happen."""

    def __init__(self, compiled: CompiledLoop) -> None:
        self.compiled = compiled
        self._outputs = {name: skill.post or tuple(skill.writes) for name, skill in compiled.skills.items()}

    def reset(self, seed: int) -> None:
        """Stateless: nothing to reset."""

    def propose(self, view: Any) -> Decision:
        """The first admissible skill with a missing or stale output, else advance, else finish."""
        store, outputs = view.store, self._outputs
        advance = None
        for d in view.admissible:
            if isinstance(d, RunSkill):
                if any(not store.is_fresh(k) for k in outputs[d.skill]):
                    return d
            elif isinstance(d, AdvanceStage):
                advance = d
        if advance is not None:
            return advance
        return FinishRun(reason="stuck: nothing admissible to do")


class RandomParams(BaseModel):
    """Mix of the random scheduler's proposals."""

    model_config = ConfigDict(extra="forbid")
    p_admissible: float = Field(0.5, ge=0, le=1, description="chance to pick from the admissible set")
    p_finish: float = Field(0.02, ge=0, le=1, description="chance to propose FinishRun")
    p_invalid: float = Field(0.05, ge=0, le=1, description="chance to propose something that is no decision")


class RandomScheduler:
    """Proposes anything — admissible or not, right phase or not, valid payload or not."""

    def __init__(self, compiled: CompiledLoop, params: RandomParams, seed: int = 0) -> None:
        self.compiled = compiled
        self.params = params
        self.rng = random.Random(seed)

    def reset(self, seed: int) -> None:
        """Reseed for the episode."""
        self.rng = random.Random(seed)

    def propose(self, view: Any) -> Any:
        """A random decision (or garbage, with ``p_invalid``)."""
        r, p = self.rng.random(), self.params
        if r < p.p_invalid:
            return self.rng.choice(["advance", None, {"kind": "run_skill"}, 42])
        if r < p.p_invalid + p.p_finish:
            return FinishRun("random")
        options = [d for d in view.admissible if not isinstance(d, FinishRun)]
        if options and self.rng.random() < p.p_admissible:
            return self.rng.choice(options)
        if self.rng.random() < 0.2:
            return AdvanceStage()
        skill = self.rng.choice(sorted(self.compiled.skills))
        phase = self.rng.choice([None, view.phase, self.rng.choice(self.compiled.order)])
        payload = self.rng.choice([{}, {}, {"bogus": 1}])
        return RunSkill(skill, payload, phase)


class ReplayParams(BaseModel):
    """Decisions to replay, in their JSON form."""

    model_config = ConfigDict(extra="forbid")
    decisions: list[dict[str, Any]] = []


class ReplayScheduler:
    """Replays a fixed decision list, then proposes FinishRun."""

    def __init__(self, decisions: Sequence[Decision | dict[str, Any]]) -> None:
        self.decisions = [d if not isinstance(d, dict) else decision_from_dict(d) for d in decisions]
        self._i = 0

    def reset(self, seed: int) -> None:
        """Back to the first decision."""
        self._i = 0

    def propose(self, view: Any) -> Decision:
        """The next recorded decision."""
        if self._i >= len(self.decisions):
            return FinishRun("replay exhausted")
        d = self.decisions[self._i]
        self._i += 1
        return d


@SCHEDULERS.register("rule", params=_NoParams)
def make_rule(params: _NoParams, compiled: CompiledLoop, seed: int) -> RuleScheduler:
    """The deterministic rule scheduler."""
    return RuleScheduler(compiled)


@SCHEDULERS.register("random", params=RandomParams)
def make_random(params: RandomParams, compiled: CompiledLoop, seed: int) -> RandomScheduler:
    """The fuzzing scheduler."""
    return RandomScheduler(compiled, params, seed)


@SCHEDULERS.register("replay", params=ReplayParams)
def make_replay(params: ReplayParams, compiled: CompiledLoop, seed: int) -> ReplayScheduler:
    """The replaying scheduler."""
    return ReplayScheduler(params.decisions)
