"""The frozen result of compiling a loop spec: skill table, phases, routes, phase graph, artifact DAG.

``CompiledLoop`` holds no runtime state; one instance serves any number of episodes. Its
:meth:`CompiledLoop.snapshot` is a sorted JSON form, so a YAML change shows up as a readable diff.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from pydantic import BaseModel

from engine.runtime.artifacts import ArtifactDag
from engine.spec.loop import LoopSpec, RolesSpec, SkillSpec


@dataclass(frozen=True, slots=True)
class Check:
    """One requirement: an artifact that must be fresh, or a predicate that must hold."""

    label: str
    kind: str | None = None  # artifact kind, for freshness checks
    predicate: Callable[..., bool] | None = None
    args: Mapping[str, Any] = field(default_factory=dict)

    def to_json(self) -> Any:
        """JSON form for snapshots and the decision schema."""
        return self.kind if self.kind is not None else {self.label: dict(self.args)}


@dataclass(frozen=True)
class CompiledSkill:
    """A skill contract bound to its registered callable, with its checks precomputed."""

    name: str
    spec: SkillSpec
    fn: Callable[..., Any]
    phases: tuple[str, ...]
    reads: tuple[tuple[str, bool], ...]  # (kind, must be fresh)
    optional: tuple[str, ...]
    writes: frozenset[str]
    post: tuple[str, ...]
    requires: tuple[Check, ...]
    payload_model: type[BaseModel] | None
    routes: frozenset[str]
    max_horizon: int | None
    chunk_artifact: str | None
    readable: frozenset[str] = frozenset()  # reads, optional reads and writes: what the skill may read
    params: Mapping[str, Any] = field(default_factory=dict)  # ``spec.params`` validated by the skill's schema, defaults filled

    @property
    def physical(self) -> bool:
        """Whether the skill may execute action chunks."""
        return self.max_horizon is not None


@dataclass(frozen=True)
class CompiledPhase:
    """A phase with its ordered skill set ``K_z``, exit evidence ``R_z`` and successor."""

    name: str
    skills: tuple[str, ...]
    exit: tuple[Check, ...]
    next: str | None
    finish_allowed: bool


@dataclass(frozen=True)
class CompiledRoute:
    """A route with its effect callable and budget."""

    name: str
    to: str
    effect: str | None
    effect_fn: Callable[..., Any] | None
    budget: str | None
    on_exhausted: str | None
    effect_writes: frozenset[str] = frozenset()


@dataclass(frozen=True, slots=True)
class Edge:
    """One transition of the phase machine."""

    trigger: str
    source: str
    dest: str
    bounded: bool

    def to_json(self) -> dict[str, Any]:
        """JSON form."""
        return {"trigger": self.trigger, "source": self.source, "dest": self.dest, "bounded": self.bounded}


@dataclass(frozen=True)
class CompiledLoop:
    """Everything the runtime needs, validated and frozen."""

    spec: LoopSpec
    order: tuple[str, ...]
    start: str
    phases: Mapping[str, CompiledPhase]
    skills: Mapping[str, CompiledSkill]
    routes: Mapping[str, CompiledRoute]
    edges: tuple[Edge, ...]
    dag: ArtifactDag
    budgets: Mapping[str, int]
    finish_requires: tuple[Check, ...]
    roles: RolesSpec = field(default_factory=RolesSpec)
    value_types: Mapping[str, Any] = field(default_factory=dict)  # kind -> class (or tuple), only checked kinds
    dispatch: Mapping[tuple[str, str], str] = field(default_factory=dict)  # (phase, trigger) -> destination

    def __post_init__(self) -> None:
        for name in ("phases", "skills", "routes", "budgets", "value_types", "dispatch"):
            object.__setattr__(self, name, MappingProxyType(dict(getattr(self, name))))

    @property
    def states(self) -> tuple[str, ...]:
        """Machine states: the phases, then the terminal pseudo-phases that are reachable."""
        terminals = sorted({e.dest for e in self.edges} - set(self.order))
        return self.order + tuple(terminals)

    def skill_phase_table(self) -> list[tuple[str, CompiledSkill]]:
        """(phase, skill) pairs in declaration order, for tables and schemas."""
        return [(p, self.skills[s]) for p in self.order for s in self.phases[p].skills]

    def decision_schema(self) -> dict[str, Any]:
        """JSON schema of the decisions a scheduler may propose (for VLM prompts, learned heads)."""
        skills = {}
        for name, skill in sorted(self.skills.items()):
            payload = skill.payload_model.model_json_schema() if skill.payload_model else {"type": "object"}
            skills[name] = {"phases": list(skill.phases), "payload": payload, "doc": skill.spec.doc}
        return {
            "kinds": ["run_skill", "advance", "finish"],
            "skills": skills,
            "phases": {p: list(self.phases[p].skills) for p in self.order},
        }

    def snapshot(self) -> dict[str, Any]:
        """Sorted JSON of states, transitions, guards and invalidation edges."""
        return {
            "loop": self.spec.name,
            "start": self.start,
            "states": list(self.states),
            "transitions": sorted((e.to_json() for e in self.edges), key=lambda e: (e["trigger"], e["source"], e["dest"])),
            "phases": {
                p: {
                    "skills": list(ph.skills),
                    "exit": [c.to_json() for c in ph.exit],
                    "next": ph.next,
                    "finish": ph.finish_allowed,
                }
                for p, ph in sorted(self.phases.items())
            },
            "skills": {
                n: {
                    "fn": s.spec.fn,
                    "phases": list(s.phases),
                    "reads": [k if fresh else {k: {"fresh": False}} for k, fresh in s.reads],
                    "optional": list(s.optional),
                    "writes": sorted(s.writes),
                    "requires": [c.to_json() for c in s.requires],
                    "routes": sorted(s.routes),
                    "failures": {c: f.model_dump(exclude_defaults=True) for c, f in sorted(s.spec.failures.items())},
                    "max_horizon": s.max_horizon,
                }
                for n, s in sorted(self.skills.items())
            },
            "routes": {
                n: {"to": r.to, "effect": r.effect, "budget": r.budget, "on_exhausted": r.on_exhausted}
                for n, r in sorted(self.routes.items())
            },
            "invalidation": {k: list(v) for k, v in sorted(self.dag.dependents.items())},
            "types": {k: a.type for k, a in sorted(self.spec.artifacts.items())},
            "roles": self.roles.model_dump(),
            "volatile": sorted(self.dag.volatile),
            "budgets": dict(sorted(self.budgets.items())),
        }
