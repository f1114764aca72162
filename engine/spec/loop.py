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

    depends_on: list[str] = []
    volatile: bool = Field(False, description="reflects the physical world: an executed chunk makes it stale")
    type: str = Field("any", description="the registered value type a write must have (engine.types.VALUE_TYPES); any: unchecked")
    doc: str = ""


class PayloadType(str, Enum):
    """Types a skill payload field may take."""

    int = "int"
    float = "float"
    str = "str"
    bool = "bool"


class PayloadField(Strict):
    """One field of a skill's payload schema (what a scheduler may pass)."""

    type: PayloadType
    default: Any = None
    required: bool = False
    min: float | None = None
    max: float | None = None
    choices: list[Any] | None = None
    doc: str = ""


class FailureSpec(Strict):
    """What a failure code means: where the loop goes and whether it is the infrastructure's fault."""

    route: str | None = None
    infra: bool = False
    doc: str = ""


class ChunkSpec(Strict):
    """A physical skill's action chunks: ``0 < H <= max_horizon``, stored as ``artifact`` before execution."""

    max_horizon: PositiveInt
    artifact: str = "action_chunk"


class ReadSpec(Strict):
    """Options of one read: ``{execution_report: {fresh: false}}`` must exist but may be stale."""

    fresh: bool = True


class SkillSpec(Strict):
    """The contract ``k = (X_k, Y_k, pre_k, exec_k, post_k, fail_k)`` of one skill. Which phases it runs in
    is declared on the phases' side only (``phases.NAME.skills``)."""

    fn: str = Field(description="a registered skill name, not an import path")
    doc: str = ""
    reads: list[str | dict[str, ReadSpec]] = Field([], description="artifact kinds read; each must exist and (unless fresh: false) be fresh")
    optional: list[str] = Field([], description="artifact kinds read if present, fresh or not")
    writes: list[str] = []
    post: list[str] | None = Field(None, description="kinds that must be written on success (default: writes)")
    requires: list[Requirement] = []
    payload: dict[str, PayloadField] = {}
    params: dict[str, Any] = Field({}, description="static arguments of the callable")
    routes: list[str] = Field([], description="routes the skill's result may request")
    failures: dict[str, FailureSpec] = {}
    chunk: ChunkSpec | None = None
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

    skills: list[str]
    exit: list[Requirement] = []
    next: str | None = Field(AUTO, description="successor on AdvanceStage; null: the phase leaves only by routes")
    doc: str = ""


class RouteSpec(Strict):
    """A route: its target phase, an optional effect, and the budget that bounds it."""

    to: str
    effect: str | None = None
    budget: str | None = None
    on_exhausted: str | None = Field(None, description="route taken instead once the budget is spent")
    doc: str = ""


class FinishSpec(Strict):
    """The finish gate ``G_finish``: from which phases FinishRun is accepted, and what it requires."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    from_: list[str] | str = Field("all", alias="from")
    requires: list[Requirement] = []


class ContextSpec(Strict):
    """The compact context ``Ψ`` budgets."""

    history: PositiveInt = 12
    errors: PositiveInt = 3


class RolesSpec(Strict):
    """Which declared names play the roles the generic runtime knows about (null: the loop has none)."""

    plan: str | None = Field(None, description="artifact kind holding the plan; episode progress is read from its statuses")
    subgoal: str | None = Field(None, description="artifact kind holding the active subgoal; chunk budgets count per version of it")
    failure: str | None = Field(None, description="artifact kind the runtime writes every failure into")
    chunk_budget: str | None = Field(None, description="budget counting chunks executed on the active subgoal")
    recovery_phase: str | None = Field(None, description="phase whose entries count as recoveries in summaries")


class LoopSpec(Strict):
    """The whole declared loop: artifacts, skills, phases (in order), routes, finish gate, budgets."""

    name: str = "default"
    start: str | None = None
    artifacts: dict[str, ArtifactSpec]
    skills: dict[str, SkillSpec]
    phases: dict[str, PhaseSpec]
    routes: dict[str, RouteSpec] = {}
    finish: FinishSpec = FinishSpec()
    budgets: dict[str, PositiveInt] = Field(description="'steps' (decisions per episode) is required")
    context: ContextSpec = ContextSpec()
    roles: RolesSpec = RolesSpec()
