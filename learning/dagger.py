"""``esk collect collect.teacher=expert``: the teacher labels the states the run's actor reaches (DAgger).

Behaviour cloning learns from the expert's states only; a learned actor drifts to states the expert never
visited (a hand 1 cm off the brick) and has no label there. With a teacher, every request goes to both
actors: with probability ``collect.teacher_share`` the teacher's chunk is executed (its frames are labels,
``action.label`` true in the dataset), otherwise the actor's own (its frames are kept for context and
marked ``action.label`` false; training never learns from them). So the teacher's labels start from where
the learned actor has taken the episode. The learned actor is never given the privileged ``world`` the
teacher reads; the choice of whose chunk runs is seeded by (episode seed, request number).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from engine import ACTORS, ConfigError
from engine.app.config import validate_model


class CollectSpec(BaseModel):
    """The ``collect`` section."""

    model_config = ConfigDict(extra="forbid")
    teacher: str | None = Field(None, description="an actor (e.g. expert) whose chunks label the run actor's states")
    teacher_share: float = Field(0.5, ge=0.0, le=1.0, description="the chance each chunk executed is the teacher's")


class TeacherMix:
    """An actor that asks ``learner`` and ``teacher`` each request and executes one of their chunks.

    ``labelled`` says whether the last chunk answered is the teacher's (:class:`learning.record.RecordingActor`
    records it with the chunk).
    """

    needs_world = True  # for the teacher; the learner's copy of the request has none

    def __init__(self, learner: Any, teacher: Any, share: float) -> None:
        self.inner, self.teacher, self.share = learner, teacher, float(share)
        self.labelled = True
        self._seed, self._n = 0, 0

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def start(self, seed: int) -> None:
        """A new episode: the draws restart from ``seed``."""
        self._seed, self._n = int(seed), 0

    def available(self) -> bool:
        """Both actors are ready."""
        return bool(self.inner.available()) and bool(self.teacher.available())

    def act(self, request: Any) -> Any:
        """Both chunks for ``request``; the teacher's with probability ``share``."""
        draw = float(np.random.default_rng([self._seed, self._n]).random())
        self._n += 1
        learner_request = request if getattr(request, "world", None) is None else dataclasses.replace(request, world=None)
        own = self.inner.act(learner_request)
        taught = self.teacher.act(request)
        self.labelled = draw < self.share
        return taught if self.labelled else own


def collect_spec(resolved: dict[str, Any]) -> CollectSpec:
    """The validated ``collect`` section of a composed config (the teacher registered, and not the actor itself)."""
    spec = validate_model(CollectSpec, resolved.get("collect") or {}, "collect")
    if spec.teacher is None:
        return spec
    ACTORS.entry(spec.teacher, "collect.teacher")
    actor = (resolved.get("actor") or {}).get("name")
    if actor is None:
        raise ConfigError(
            "collect.teacher", "a teacher labels the states of the run's actor, but there is no actor", hint="add actor=learned"
        )
    if spec.teacher == actor:
        raise ConfigError(
            "collect.teacher",
            f"the teacher is the run's actor ('{actor}'): its labels would only repeat the demonstrations",
            value=spec.teacher,
            hint="run a learned actor (actor=learned actor.checkpoint=…) with collect.teacher=expert",
        )
    return spec


def teacher_for(spec: CollectSpec, env: Any) -> Any:
    """The teacher actor of ``spec`` built on ``env`` with its default parameters, or ``None`` without one."""
    if spec.teacher is None:
        return None
    entry = ACTORS.entry(spec.teacher, "collect.teacher")
    model = entry.meta.get("params")
    return entry.fn(validate_model(model, {}, "collect.teacher") if model is not None else None, env)
