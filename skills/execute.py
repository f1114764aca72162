"""Execute: ask the actor for one bounded chunk and hand it to the runtime, which checks ``R_act`` first."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from enum import Enum

from pydantic import BaseModel, ConfigDict, Field, PositiveInt

from engine.errors import InfraFailure
from engine.registry import SKILLS


class Conditioning(str, Enum):
    """What the actor is conditioned on."""

    subgoal = "subgoal"
    task = "task"


from engine.runtime.skill_context import SkillContext
from engine.types import ActiveSubgoal, Observation, Subgoal
from skills.memory import memory_readings


class ExecuteParams(BaseModel):
    """``execute_chunk``'s params."""

    model_config = ConfigDict(extra="forbid")
    conditioning: Conditioning = Field(
        Conditioning.subgoal, description="subgoal, or task: the actor gets only the instruction (the no_subtask ablation)"
    )
    horizon: PositiveInt | None = Field(None, description="actions per chunk (default: the actor's own horizon)")


@SKILLS.register("execute_chunk", params=ExecuteParams)
def execute_chunk(ctx: SkillContext) -> None:
    """One chunk for the active subgoal (or, with ``conditioning: task``, for the whole instruction).

    The request's observation is the latest one plus what the loop remembers (``world_state.memory``, when the
    contract reads ``world_state``): a remembered place reads like a region (``box_start/center``, ``/half``).
    """
    if ctx.actor is None:
        raise InfraFailure("actor_unavailable", "no actor is configured")
    active: ActiveSubgoal = ctx.read("subgoal")
    obs: Observation = ctx.read("observation")
    plan = ctx.read("plan")
    world_state = ctx.read("world_state") if "world_state" in ctx.skill.readable else None
    observation = {**obs.data, **memory_readings((world_state or {}).get("memory"), obs.data)}
    horizon = int(ctx.params["horizon"] or getattr(ctx.actor, "horizon", 16))
    whole_task = ctx.params["conditioning"] == Conditioning.task  # the actor is not told which subgoal is active
    request = ctx.request(
        instruction=ctx.instruction,
        subgoal=None if whole_task else active.subgoal,
        observation=observation,
        horizon=horizon,
        world=ctx.env.world() if getattr(ctx.actor, "needs_world", False) else None,
        plan=tuple(plan.subgoals) if plan is not None else (),
        subgoal_index=-1 if whole_task else active.index,
        chunks_on_subgoal=0 if whole_task else ctx.chunks_on_subgoal,
        action_spec=ctx.env.action_spec,
        task=ctx.env.task_name,
        entities=entity_keys(observation, plan.subgoals if plan is not None else (active.subgoal,)),
    )
    reply = ctx.actor.act(request)
    ctx.write("execution_report", ctx.act(reply, request))


def entity_keys(observation: Mapping[str, object], subgoals: Iterable[Subgoal]) -> dict[str, tuple[str, ...]]:
    """Every name the subgoals mention -> the observation keys holding its readings (sensors are keyed by name)."""
    names = {arg for s in subgoals for arg in s.args}
    return {name: tuple(sorted(k for k in observation if k.startswith(f"{name}/"))) for name in sorted(names)}
