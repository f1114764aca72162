"""The loop spec: pydantic models for what a user declares in ``conf/loop/*.yaml``.

These models check *shape* (types, unknown keys, ranges). Cross-references — a skill reading an artifact
nobody writes, a route to an unknown phase — are the compiler's job (``engine.compile.compiler``), which knows
the registries.
"""

from __future__ import annotations

from enum import Enum
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, PositiveInt

#: Pseudo-phases the loop can route to; they end the episode.
FINISH = "FINISH"
ABORT = "ABORT"
TERMINALS = (FINISH, ABORT)
#: ``next: auto`` means "the phase after this one in declaration order".
AUTO = "auto"


class Strict(BaseModel):
    """Base model: unknown keys are errors, values are immutable after validation."""

    model_config = ConfigDict(extra="forbid", frozen=True)


#: A requirement is an artifact kind that must exist and be fresh (``plan``) or a registered predicate
#: with arguments (``{readiness_passed: {}}``).
Requirement = str | dict[str, dict[str, Any]]


class ArtifactSpec(Strict):
    """One artifact kind and the kinds it is computed from."""

    depends_on: list[str] = Field([], description="kinds this one is computed from: a new version of any makes it stale")
    volatile: bool = Field(False, description="reflects the physical world: an executed chunk makes it stale")
    type: str = Field("any", description="the registered value type a write must have (engine.types.VALUE_TYPES); any: unchecked")
    doc: str = Field("", description="what it holds")


class PayloadType(str, Enum):
    """Types a skill payload field may take."""

    int = "int"
    float = "float"
    str = "str"
    bool = "bool"


class PayloadField(Strict):
    """One field of a skill's payload schema (what a scheduler may pass)."""

    type: PayloadType = Field(description="value type")
    default: Any = Field(None, description="used when the scheduler passes none")
    required: bool = Field(False, description="the scheduler must pass it")
    min: float | None = Field(None, description="smallest allowed number")
    max: float | None = Field(None, description="largest allowed number")
    choices: list[Any] | None = Field(None, description="allowed values")
    doc: str = Field("", description="a note for readers")


class FailureSpec(Strict):
    """What a failure code means: where the loop goes and whether it is the infrastructure's fault."""

    route: str | None = Field(None, description="the route taken after this failure (none: the loop goes on)")
    infra: bool = Field(False, description="an infrastructure failure (recorded apart from agent failures)")
    doc: str = Field("", description="a note for readers")


class ChunkSpec(Strict):
    """A physical skill's action chunks: ``0 < H <= max_horizon``, stored as ``artifact`` before execution."""

    max_horizon: PositiveInt = Field(description="H_max: the longest chunk allowed")
    artifact: str = Field("action_chunk", description="the kind the chunk is stored as")


class ReadSpec(Strict):
    """Options of one read: ``{execution_report: {fresh: false}}`` must exist but may be stale."""

    fresh: bool = Field(True, description="false: the artifact may be stale")


class SkillSpec(Strict):
    """The contract ``k = (X_k, Y_k, pre_k, exec_k, post_k, fail_k)`` of one skill. Which phases it runs in
    is declared on the phases' side only (``phases.NAME.skills``)."""

    fn: str = Field(description="a registered skill name, not an import path")
    doc: str = Field("", description="what the skill does")
    reads: list[str | dict[str, ReadSpec]] = Field(
        [], description="artifact kinds read; each must exist and (unless fresh: false) be fresh"
    )
    optional: list[str] = Field([], description="artifact kinds read if present, fresh or not")
    writes: list[str] = Field([], description="artifact kinds it writes (an undeclared write is a contract violation)")
    post: list[str] | None = Field(None, description="kinds that must be written on success (default: writes)")
    requires: list[Requirement] = Field([], description="prerequisites: a fresh artifact kind, or {predicate: {args}}")
    payload: dict[str, PayloadField] = Field({}, description="the schema of the payload a scheduler passes")
    params: dict[str, Any] = Field({}, description="static arguments of the callable")
    routes: list[str] = Field([], description="routes the skill's result may request")
    failures: dict[str, FailureSpec] = Field({}, description="failure code → route (and whether it is an infrastructure failure)")
    chunk: ChunkSpec | None = Field(None, description="for a physical skill: the largest chunk R_act lets through")
    max_calls: PositiveInt | None = Field(None, description="calls allowed per episode")

    def read_kinds(self) -> list[tuple[str, bool]]:
        """``(kind, must_be_fresh)`` for every read, in order."""
        out: list[tuple[str, bool]] = []
        for item in self.reads:
            if isinstance(item, str):
                out.append((item, True))
            else:
                out.extend((kind, opt.fresh) for kind, opt in item.items())
        return out


class PhaseSpec(Strict):
    """One phase: its skill set ``K_z``, its exit evidence ``R_z`` and its successor."""

    skills: list[str] = Field(description="skills admissible in this phase")
    exit: list[Requirement] = Field([], description="exit evidence R_z: what must hold to advance")
    next: str | None = Field(AUTO, description="successor on AdvanceStage; null: the phase leaves only by routes")
    doc: str = Field("", description="a note for readers")


class RouteSpec(Strict):
    """A route: its target phase, an optional effect, and the budget that bounds it."""

    to: str = Field(description="the phase the route goes to")
    effect: str | None = Field(None, description="a registered route effect applied on the way")
    budget: str | None = Field(None, description="the budget each use spends")
    on_exhausted: str | None = Field(None, description="route taken instead once the budget is spent")
    doc: str = Field("", description="a note for readers")


class FinishSpec(Strict):
    """The finish gate ``G_finish``: from which phases FinishRun is accepted, and what it requires."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    from_: list[str] | str = Field("all", alias="from", description="phases FinishRun may be proposed in")
    requires: list[Requirement] = Field([], description="what must hold to finish")


class ContextSpec(Strict):
    """The compact context ``Ψ`` budgets."""

    history: PositiveInt = Field(12, description="events kept in Ψ's history")
    errors: PositiveInt = Field(3, description="recent errors kept in Ψ")


class RolesSpec(Strict):
    """Which declared names play the roles the generic runtime knows about (null: the loop has none)."""

    plan: str | None = Field(None, description="artifact kind holding the plan; episode progress is read from its statuses")
    subgoal: str | None = Field(None, description="artifact kind holding the active subgoal; chunk budgets count per version of it")
    failure: str | None = Field(None, description="artifact kind the runtime writes every failure into")
    chunk_budget: str | None = Field(None, description="budget counting chunks executed on the active subgoal")
    recovery_phase: str | None = Field(None, description="phase whose entries count as recoveries in summaries")


class LoopSpec(Strict):
    """The whole declared loop: artifacts, skills, phases (in order), routes, finish gate, budgets."""

    name: str = Field("default", description="the loop's name (shown by esk check, recorded in traces)")
    start: str | None = Field(None, description="the first phase (default: the first one listed)")
    artifacts: dict[str, ArtifactSpec] = Field(description="artifact kinds, by name, with the kinds each is computed from")
    skills: dict[str, SkillSpec] = Field(description="skill contracts, by name")
    phases: dict[str, PhaseSpec] = Field(description="phases in order, each with its skills and exit evidence")
    routes: dict[str, RouteSpec] = Field({}, description="where verifier and recovery outcomes send the loop")
    finish: FinishSpec = Field(FinishSpec(), description="when FinishRun is allowed")
    budgets: dict[str, PositiveInt] = Field(description="'steps' (decisions per episode) is required")
    context: ContextSpec = Field(ContextSpec(), description="how much history the compact context Ψ keeps")
    roles: RolesSpec = Field(
        RolesSpec(), description="which declared names play the roles the generic runtime knows (plan, subgoal, failure, …)"
    )
