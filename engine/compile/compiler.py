"""Compile a validated :class:`~engine.spec.loop.LoopSpec` into a frozen :class:`~engine.compile.compiled.CompiledLoop`.

Every static check raises :class:`~engine.errors.ConfigError` naming the config key path and what to do:
unknown names (with "did you mean"), a read no skill produces, exit evidence the phase cannot produce,
routes to unknown phases, unreachable phases, no way to finish, ``depends_on`` cycles, and loop cycles that
no budget bounds.
"""

from __future__ import annotations

import inspect
import itertools
from collections.abc import Iterable, Mapping
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, create_model

from engine.compile.compiled import Check, CompiledLoop, CompiledPhase, CompiledRoute, CompiledSkill, Edge
from engine.compile.machine import build_machine, dispatch_table
from engine.errors import ConfigError, did_you_mean, unknown_name
from engine.registry import EFFECTS, PREDICATES, SKILLS
from engine.runtime.artifacts import ArtifactDag
from engine.spec.loop import AUTO, FINISH, TERMINALS, LoopSpec, PayloadField, Requirement, SkillSpec
from engine.types import VALUE_TYPES

_PY_TYPES = {"int": int, "float": float, "str": str, "bool": bool}


def compile_loop(spec: LoopSpec, path: str = "loop") -> CompiledLoop:
    """Run every static check on ``spec`` and build the frozen loop."""
    dag = _compile_dag(spec, path)
    order = tuple(spec.phases)
    if not order:
        raise ConfigError(f"{path}.phases", "the loop declares no phase", hint="declare at least one phase")
    start = spec.start or order[0]
    _known(start, order, f"{path}.start", "phase")
    if "steps" not in spec.budgets:
        raise ConfigError(f"{path}.budgets", "no 'steps' budget", hint="add budgets.steps: the decisions allowed per episode")
    _check_roles(spec, path)
    value_types = _value_types(spec, path)
    routes = {n: _compile_route(spec, n, f"{path}.routes.{n}") for n in spec.routes}
    _check_phase_skills(spec, path)
    skills = {n: _compile_skill(spec, n, s, f"{path}.skills.{n}") for n, s in spec.skills.items()}
    finish_from = order if spec.finish.from_ == "all" else tuple(_as_list(spec.finish.from_))
    for i, p in enumerate(finish_from):
        _known(p, order, f"{path}.finish.from[{i}]", "phase")
    phases = {n: _compile_phase(spec, n, order, skills, n in finish_from, f"{path}.phases.{n}") for n in order}
    finish_requires = tuple(_check(r, spec, f"{path}.finish.requires[{i}]") for i, r in enumerate(spec.finish.requires))
    _check_producers(spec, phases, skills, path)
    edges = _edges(spec, phases, skills, routes)
    _check_reachable(start, order, edges, path)
    _check_bounded(edges, path)
    _check_producer_order(spec, start, phases, skills, routes, edges, path)
    states = order + tuple(sorted({e.dest for e in edges} - set(order)))
    dispatch = dispatch_table(build_machine(states, start, edges))
    return CompiledLoop(
        spec, order, start, phases, skills, routes, edges, dag, dict(spec.budgets), finish_requires, spec.roles, value_types, dispatch
    )


# ---------------------------------------------------------------- roles and value types


def _check_roles(spec: LoopSpec, path: str) -> None:
    """Each role names a declared artifact kind, budget or phase."""
    roles = spec.roles
    for role in ("plan", "subgoal", "failure"):
        kind = getattr(roles, role)
        if kind is not None:
            _known(kind, spec.artifacts, f"{path}.roles.{role}", "artifact kind")
    if roles.chunk_budget is not None:
        _known(roles.chunk_budget, spec.budgets, f"{path}.roles.chunk_budget", "budget")
    if roles.recovery_phase is not None:
        _known(roles.recovery_phase, spec.phases, f"{path}.roles.recovery_phase", "phase")


def _value_types(spec: LoopSpec, path: str) -> dict[str, Any]:
    """kind -> the class its writes must be instances of (kinds typed ``any`` are left out)."""
    out: dict[str, Any] = {}
    for kind, art in spec.artifacts.items():
        _known(art.type, VALUE_TYPES, f"{path}.artifacts.{kind}.type", "value type")
        if VALUE_TYPES[art.type] is not None:
            out[kind] = VALUE_TYPES[art.type]
    return out


def _check_phase_skills(spec: LoopSpec, path: str) -> None:
    for pname, phase in spec.phases.items():
        for i, skill_name in enumerate(phase.skills):
            _known(skill_name, spec.skills, f"{path}.phases.{pname}.skills[{i}]", "skill")


# ---------------------------------------------------------------- artifacts


def _compile_dag(spec: LoopSpec, path: str) -> ArtifactDag:
    kinds = list(spec.artifacts)
    for kind, art in spec.artifacts.items():
        for i, dep in enumerate(art.depends_on):
            _known(dep, kinds, f"{path}.artifacts.{kind}.depends_on[{i}]", "artifact kind")
    cycle = _find_cycle({k: a.depends_on for k, a in spec.artifacts.items()})
    if cycle:
        chain = " -> ".join(cycle)
        raise ConfigError(
            f"{path}.artifacts.{cycle[0]}.depends_on",
            f"depends_on has a cycle: {chain}",
            hint="an artifact cannot depend on itself, even through others; remove one edge",
        )
    return ArtifactDag({k: a.depends_on for k, a in spec.artifacts.items()}, [k for k, a in spec.artifacts.items() if a.volatile])


def _find_cycle(graph: Mapping[str, Iterable[str]]) -> list[str] | None:
    """Return one cycle as a node list (first node repeated at the end), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in graph.get(node, ()):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in graph:
        if node not in state and (found := visit(node)):
            return found
    return None


# ---------------------------------------------------------------- names and checks


def _known(name: str, choices: Iterable[str], path: str, kind: str) -> None:
    choices = list(choices)
    if name not in choices:
        raise unknown_name(path, kind, name, choices)


def _as_list(value: str | list[str]) -> list[str]:
    return [value] if isinstance(value, str) else list(value)


def _check(req: Requirement, spec: LoopSpec, path: str) -> Check:
    """Compile one requirement: an artifact kind (must be fresh) or ``{predicate: {args}}``."""
    if isinstance(req, str):
        _known(req, spec.artifacts, path, "artifact kind")
        return Check(label=f"fresh({req})", kind=req)
    if len(req) != 1:
        raise ConfigError(path, f"a requirement names one predicate, got {sorted(req)}", hint="split it into one list item each")
    ((name, args),) = req.items()
    entry = PREDICATES.entry(name, f"{path}.{name}")
    args = dict(args or {})
    try:
        inspect.signature(entry.fn).bind(None, **args)
    except TypeError as e:
        params = [p for p in inspect.signature(entry.fn).parameters][1:]
        raise ConfigError(f"{path}.{name}", f"bad arguments {args} ({e})", hint=f"predicate '{name}' takes {params}") from e
    for key in ("kind", "kinds"):
        for i, kind in enumerate(_as_list(args.get(key, []))):
            _known(kind, spec.artifacts, f"{path}.{name}.{key}" + (f"[{i}]" if key == "kinds" else ""), "artifact kind")
    return Check(label=name, predicate=entry.fn, args=args)


# ---------------------------------------------------------------- routes, skills, phases


def _compile_route(spec: LoopSpec, name: str, path: str) -> CompiledRoute:
    route = spec.routes[name]
    _known(route.to, list(spec.phases) + list(TERMINALS), f"{path}.to", "phase")
    effect_fn, effect_writes = None, frozenset()
    if route.effect is not None:
        entry = EFFECTS.entry(route.effect, f"{path}.effect")
        effect_fn, effect_writes = entry.fn, frozenset(entry.meta.get("writes", ()))
        for kind in effect_writes:
            _known(kind, spec.artifacts, f"{path}.effect", f"artifact kind (written by effect '{route.effect}')")
        for redirect in entry.meta.get("redirects", ()):
            if redirect not in spec.routes:
                raise ConfigError(
                    f"{path}.effect",
                    f"effect '{route.effect}' may redirect to route '{redirect}', which is not declared",
                    hint=f"declare loop.routes.{redirect}",
                )
    if route.budget is not None:
        _known(route.budget, spec.budgets, f"{path}.budget", "budget")
    if route.on_exhausted is not None:
        if route.budget is None:
            raise ConfigError(f"{path}.on_exhausted", "on_exhausted without a budget", hint="add budget: NAME or drop on_exhausted")
        _known(route.on_exhausted, spec.routes, f"{path}.on_exhausted", "route")
        if route.on_exhausted == name:
            raise ConfigError(f"{path}.on_exhausted", "a route cannot fall back to itself", hint="name another route")
    return CompiledRoute(name, route.to, route.effect, effect_fn, route.budget, route.on_exhausted, effect_writes)


def _compile_skill(spec: LoopSpec, name: str, skill: SkillSpec, path: str) -> CompiledSkill:
    entry = SKILLS.entry(skill.fn, f"{path}.fn")
    fn = entry.fn
    params = _skill_params(entry.meta.get("params"), skill, f"{path}.params")
    reads = tuple(skill.read_kinds())
    for i, (kind, _) in enumerate(reads):
        _known(kind, spec.artifacts, f"{path}.reads[{i}]", "artifact kind")
    for field_name in ("optional", "writes"):
        for i, kind in enumerate(getattr(skill, field_name)):
            _known(kind, spec.artifacts, f"{path}.{field_name}[{i}]", "artifact kind")
    post = tuple(skill.writes if skill.post is None else skill.post)
    for i, kind in enumerate(post):
        if kind not in skill.writes:
            raise ConfigError(f"{path}.post[{i}]", f"post names '{kind}', which the skill does not write", hint=f"add it to {path}.writes")
    requires = tuple(_check(r, spec, f"{path}.requires[{i}]") for i, r in enumerate(skill.requires))
    if skill.chunk is not None and skill.chunk.artifact not in skill.writes:
        raise ConfigError(
            f"{path}.chunk.artifact",
            f"chunks are stored as '{skill.chunk.artifact}', which the skill does not write",
            hint=f"add it to {path}.writes",
        )
    for i, route in enumerate(skill.routes):
        _known(route, spec.routes, f"{path}.routes[{i}]", "route")
    for code, failure in skill.failures.items():
        if failure.route is not None:
            _known(failure.route, spec.routes, f"{path}.failures.{code}.route", "route")
    return CompiledSkill(
        name=name,
        spec=skill,
        fn=fn,
        phases=tuple(p for p, ph in spec.phases.items() if name in ph.skills),
        reads=reads,
        optional=tuple(skill.optional),
        writes=frozenset(skill.writes),
        post=post,
        requires=requires,
        payload_model=_payload_model(name, skill.payload, f"{path}.payload"),
        routes=frozenset(skill.routes),
        max_horizon=skill.chunk.max_horizon if skill.chunk else None,
        chunk_artifact=skill.chunk.artifact if skill.chunk else None,
        readable=frozenset(k for k, _ in reads) | frozenset(skill.optional) | frozenset(skill.writes),
        params=params,
    )


def _skill_params(model: type[BaseModel] | None, skill: SkillSpec, path: str) -> dict[str, Any]:
    """``params`` checked against the schema the callable was registered with (none: it takes no params)."""
    if model is None:
        if skill.params:
            raise ConfigError(f"{path}.{next(iter(skill.params))}", f"skill '{skill.fn}' takes no params", hint=f"remove {path}")
        return {}
    try:
        return model.model_validate(dict(skill.params)).model_dump()
    except ValidationError as e:
        first = e.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        if first["type"] == "extra_forbidden":
            hint = did_you_mean(str(first["loc"][0]), model.model_fields) or f"known params: {', '.join(model.model_fields)}"
            raise ConfigError(f"{path}.{where}", f"unknown param of skill '{skill.fn}'", hint=hint) from None
        raise ConfigError(
            f"{path}.{where}", f"{first['msg']} (got {first.get('input')!r})", hint=f"see the params of skill '{skill.fn}'"
        ) from None


def _payload_model(skill: str, fields: Mapping[str, PayloadField], path: str) -> type[BaseModel] | None:
    """Build the pydantic model a payload is validated with (None: the skill takes no payload)."""
    if not fields:
        return None
    defs: dict[str, Any] = {}
    for name, f in fields.items():
        typ: Any = Literal[tuple(f.choices)] if f.choices else _PY_TYPES[f.type.value]
        _check_default(f, f"{path}.{name}.default")
        if f.required:
            defs[name] = (typ, Field(..., ge=f.min, le=f.max, description=f.doc))
        else:
            defs[name] = (typ | None, Field(f.default, ge=f.min, le=f.max, description=f.doc))
    return create_model(f"{skill}_payload", __config__=ConfigDict(extra="forbid"), **defs)


def _check_default(f: PayloadField, path: str) -> None:
    value = f.default
    if value is None:
        return
    ok = isinstance(value, _PY_TYPES[f.type.value]) or (f.type.value == "float" and isinstance(value, int))
    ok = ok and (f.choices is None or value in f.choices)
    ok = ok and (f.min is None or value >= f.min) and (f.max is None or value <= f.max)
    if not ok:
        raise ConfigError(
            path, f"default {value!r} does not satisfy its own schema", value=value, hint="fix default, type, min, max or choices"
        )


def _compile_phase(
    spec: LoopSpec, name: str, order: tuple[str, ...], skills: Mapping[str, CompiledSkill], finish: bool, path: str
) -> CompiledPhase:
    phase = spec.phases[name]
    exit_checks = tuple(_check(r, spec, f"{path}.exit[{i}]") for i, r in enumerate(phase.exit))
    nxt = phase.next
    if nxt == AUTO:
        index = order.index(name)
        nxt = order[index + 1] if index + 1 < len(order) else None
    elif nxt is not None:
        _known(nxt, list(order) + list(TERMINALS), f"{path}.next", "phase")
    return CompiledPhase(name, tuple(phase.skills), exit_checks, nxt, finish)


def _check_producers(spec: LoopSpec, phases: Mapping[str, CompiledPhase], skills: Mapping[str, CompiledSkill], path: str) -> None:
    produced: set[str] = {spec.roles.failure} & set(spec.artifacts)  # the runtime writes failure evidence itself
    for p in phases.values():
        for s in p.skills:
            produced |= skills[s].writes
    for route in spec.routes.values():
        if route.effect:
            produced |= set(EFFECTS.entry(route.effect).meta.get("writes", ()))
    for name, skill in skills.items():
        if not any(name in phases[p].skills for p in skill.phases):
            continue  # declared but unused: nothing reads through it
        for i, (kind, _) in enumerate(skill.reads):
            if kind not in produced:
                raise ConfigError(
                    f"{path}.skills.{name}.reads[{i}]",
                    f"skill '{name}' reads '{kind}', which no skill in the loop's phases writes",
                    hint=f"add a skill that writes '{kind}' to a phase, or drop the read",
                )
    for pname, phase in phases.items():
        writable = set().union(*(skills[s].writes for s in phase.skills)) if phase.skills else set()
        for i, check in enumerate(phase.exit):
            if check.kind is not None and check.kind not in writable:
                raise ConfigError(
                    f"{path}.phases.{pname}.exit[{i}]",
                    f"exit evidence '{check.kind}' cannot be produced in phase '{pname}': none of its skills {list(phase.skills)} writes it",
                    hint=f"add a skill writing '{check.kind}' to loop.phases.{pname}.skills, or change the exit",
                )


# ---------------------------------------------------------------- the phase graph


def _route_sources(spec: LoopSpec, phases: Mapping[str, CompiledPhase], skills: Mapping[str, CompiledSkill]) -> dict[str, set[str]]:
    """Phases from which each route can be taken (a skill there may request it, directly or as fallback)."""
    sources: dict[str, set[str]] = {r: set() for r in spec.routes}
    for pname, phase in phases.items():
        for s in phase.skills:
            skill = skills[s]
            for r in set(skill.routes) | {f.route for f in skill.spec.failures.values() if f.route}:
                sources[r].add(pname)
    changed = True
    while changed:  # fallbacks and effect redirects are reachable from the same phases
        changed = False
        for name, route in spec.routes.items():
            follow = [route.on_exhausted] if route.on_exhausted else []
            if route.effect:
                follow += list(EFFECTS.entry(route.effect).meta.get("redirects", ()))
            for other in follow:
                if not sources[name] <= sources[other]:
                    sources[other] |= sources[name]
                    changed = True
    return sources


def _edges(
    spec: LoopSpec, phases: Mapping[str, CompiledPhase], skills: Mapping[str, CompiledSkill], routes: Mapping[str, CompiledRoute]
) -> tuple[Edge, ...]:
    edges: list[Edge] = []
    for pname, phase in phases.items():
        if phase.next is not None:
            edges.append(Edge("advance", pname, phase.next, bounded=False))
        if phase.finish_allowed:
            edges.append(Edge("finish", pname, FINISH, bounded=True))
    for rname, sources in _route_sources(spec, phases, skills).items():
        route = routes[rname]
        bounded = route.budget is not None or bool(route.effect and EFFECTS.entry(route.effect).meta.get("bounded"))
        edges.extend(Edge(f"route_{rname}", src, route.to, bounded) for src in sorted(sources))
    return tuple(edges)


def _check_reachable(start: str, order: tuple[str, ...], edges: tuple[Edge, ...], path: str) -> None:
    seen, frontier = {start}, [start]
    while frontier:
        node = frontier.pop()
        for e in edges:
            if e.source == node and e.dest not in seen:
                seen.add(e.dest)
                frontier.append(e.dest)
    for phase in order:
        if phase not in seen:
            raise ConfigError(
                f"{path}.phases.{phase}",
                f"phase '{phase}' is unreachable from '{start}'",
                hint="route to it (loop.routes.*.to), make a phase's next point to it, or remove it",
            )
    if FINISH not in seen:
        raise ConfigError(
            f"{path}.finish",
            "FinishRun is unreachable: no reachable phase accepts finish and no route goes to FINISH",
            hint="set loop.finish.from to include a phase, or add a route with to: FINISH",
        )


def _check_bounded(edges: tuple[Edge, ...], path: str) -> None:
    graph: dict[str, list[str]] = {}
    for e in edges:
        if not e.bounded:
            graph.setdefault(e.source, []).append(e.dest)
    cycle = _find_cycle(graph)
    if cycle:
        hops = [f"{a} -> {b}" for a, b in itertools.pairwise(cycle)]
        triggers = sorted({e.trigger for e in edges if not e.bounded and f"{e.source} -> {e.dest}" in hops})
        raise ConfigError(
            f"{path}.routes",
            f"the loop path {' -> '.join(cycle)} is bounded by no budget (unbounded transitions: {', '.join(triggers)})",
            hint="give a route on that path a budget (loop.routes.NAME.budget) or break the cycle",
        )


def _check_producer_order(
    spec: LoopSpec,
    start: str,
    phases: Mapping[str, CompiledPhase],
    skills: Mapping[str, CompiledSkill],
    routes: Mapping[str, CompiledRoute],
    edges: tuple[Edge, ...],
    path: str,
) -> None:
    """Refuse a read that, on some path into its phase, no skill can have produced yet.

    Must-analysis over the phase graph: what is *available* on entering a phase is what every path into it
    may have written (a phase's skills may all have run before it is left; a route's effect writes on the
    way). A skill's required reads must be available on entry or written in its own phase. Such a read would
    otherwise leave the skill never admissible on that path, and the run would end "stuck".
    """
    everything = set(spec.artifacts)
    base = {spec.roles.failure} & everything  # written by the runtime whenever a failure is recorded
    writes = {p: set().union(*(skills[s].writes for s in ph.skills)) if ph.skills else set() for p, ph in phases.items()}
    incoming: dict[str, list[tuple[str, frozenset[str]]]] = {p: [] for p in phases}
    for e in edges:
        if e.dest in incoming:
            route = routes.get(e.trigger.removeprefix("route_")) if e.trigger.startswith("route_") else None
            incoming[e.dest].append((e.source, route.effect_writes if route else frozenset()))
    avail = {p: set(everything) for p in phases}
    avail[start] = set(base)
    changed = True
    while changed:
        changed = False
        for p in phases:
            sets = [avail[src] | writes[src] | eff for src, eff in incoming[p]]
            new = set(base) if p == start else set(base) | (set.intersection(*sets) if sets else set())
            if new != avail[p]:
                avail[p], changed = new, True
    for pname, phase in phases.items():
        here = avail[pname] | writes[pname]
        for sname in phase.skills:
            for i, (kind, _) in enumerate(skills[sname].reads):
                if kind not in here:
                    producers = sorted(p for p in phases if kind in writes[p])
                    raise ConfigError(
                        f"{path}.skills.{sname}.reads[{i}]",
                        f"skill '{sname}' in phase '{pname}' reads '{kind}', which no skill can have produced on some path into '{pname}' "
                        f"(it is written only in {', '.join(producers) or 'no phase'})",
                        hint=f"move the read to loop.skills.{sname}.optional, or produce '{kind}' in '{pname}' or in every phase before it",
                    )
