"""Guards (paper §3.4–3.5): ``G_skill``, ``G_advance``, ``G_finish``, ``R_act`` and the admissible set.

Each guard returns ``None`` when it holds and a :class:`~engine.runtime.decisions.Blocked` otherwise. The admissible
set ``A_t = G_state(K_z, s_t)`` is computed from the compiled contract with the same checks, so what a
scheduler is offered and what the runtime accepts can never disagree.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

from pydantic import ValidationError

from engine.compile.compiled import Check, CompiledLoop, CompiledSkill
from engine.lazy import np
from engine.runtime.artifacts import stamp_of
from engine.runtime.decisions import AdvanceStage, BlockCode, Blocked, Decision, FinishRun, RunSkill
from engine.runtime.state import EpisodeState
from engine.types import ActionChunk, ActionSpec

#: Tolerance on action bounds (float round-off from actors that clip in float32).
BOUNDS_EPS = 1e-6


def unmet(checks: tuple[Check, ...], state: EpisodeState) -> Check | None:
    """The first requirement that does not hold now, or None (nothing is built: the admissible set asks this of
    every skill each decision, and most of its answers are "not now")."""
    store = state.store
    for check in checks:
        if check.kind is not None:
            if not store.is_fresh(check.kind):  # a kind with no artifact is not fresh either
                return check
        elif not check.predicate(state, **check.args):  # type: ignore[misc]
            return check
    return None


def blocked_by(check: Check, state: EpisodeState) -> Blocked:
    """Why ``check`` does not hold, as a Blocked."""
    if check.kind is None:
        return Blocked(BlockCode.prerequisite_unmet, f"{check.label} does not hold", {"predicate": check.label})
    return _absent_or_stale(state, check.kind, f"'{check.kind}'")


def _absent_or_stale(state: EpisodeState, kind: str, subject: str) -> Blocked:
    """The refusal for an artifact ``kind`` that is required but missing or stale (``subject`` starts the message)."""
    if not state.store.has(kind):
        return Blocked(BlockCode.missing_input, f"{subject} does not exist", {"kind": kind})
    return Blocked(BlockCode.stale_input, f"{subject} is stale", {"kind": kind})


def check_all(checks: tuple[Check, ...], state: EpisodeState) -> Blocked | None:
    """The first failing requirement as a Blocked, or None if all hold."""
    check = unmet(checks, state)
    return None if check is None else blocked_by(check, state)


#: What :func:`skill_unmet` answers for a skill that used its call budget.
CALLS_SPENT = "calls"


def skill_unmet(skill: CompiledSkill, state: EpisodeState) -> str | tuple[str, bool] | Check | None:
    """What first stops ``skill`` now: :data:`CALLS_SPENT`, a read ``(kind, must_be_fresh)``, a requirement, or
    None when its contract holds (reads present, fresh where required, prerequisites, call budget)."""
    if skill.spec.max_calls is not None and state.skill_calls[skill.name] >= skill.spec.max_calls:
        return CALLS_SPENT
    store = state.store
    for read in skill.reads:
        kind, must_be_fresh = read
        if not (store.is_fresh(kind) if must_be_fresh else store.has(kind)):
            return read
    return unmet(skill.requires, state)


def skill_precondition(skill: CompiledSkill, state: EpisodeState) -> Blocked | None:
    """:func:`skill_unmet` as a Blocked."""
    why = skill_unmet(skill, state)
    if why is None:
        return None
    if why is CALLS_SPENT:
        return Blocked(BlockCode.budget_exhausted, f"'{skill.name}' used its {skill.spec.max_calls} calls")
    if isinstance(why, Check):
        return blocked_by(why, state)
    kind = why[0]
    return _absent_or_stale(state, kind, f"'{skill.name}' reads '{kind}', which")


def g_skill(
    compiled: CompiledLoop, state: EpisodeState, d: RunSkill, held: tuple[Decision, ...] = ()
) -> tuple[dict[str, Any] | None, Blocked | None]:
    """``G_skill``: stage matches, ``k ∈ K_z``, prerequisites hold, payload valid. Returns (payload, blocked).
    ``held``: decisions whose guard is known to hold in this very state (the admissible set just computed)."""
    skill = compiled.skills.get(d.skill)
    if skill is None:
        return None, Blocked(BlockCode.unknown_skill, f"no skill named '{d.skill}'")
    if d.phase is not None and d.phase != state.phase:
        return None, Blocked(BlockCode.wrong_phase, f"decision is for phase '{d.phase}', the loop is in '{state.phase}'")
    if d.skill not in compiled.phases[state.phase].skills:
        return None, Blocked(BlockCode.not_admissible, f"'{d.skill}' is not a skill of phase '{state.phase}'")
    blocked = None if run_skill(d.skill) in held else skill_precondition(skill, state)
    if blocked is not None:
        return None, blocked
    return validate_payload(skill, d.payload)


def validate_payload(skill: CompiledSkill, payload: Mapping[str, Any]) -> tuple[dict[str, Any] | None, Blocked | None]:
    """Check a payload against the skill's schema; return the validated payload or why not."""
    if skill.payload_model is None:
        if payload:
            return None, Blocked(BlockCode.bad_payload, f"'{skill.name}' takes no payload, got {sorted(payload)}")
        return {}, None
    try:
        model = skill.payload_model.model_validate(dict(payload))
    except ValidationError as e:
        first = e.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        return None, Blocked(BlockCode.bad_payload, f"payload.{where}: {first['msg']}")
    return model.model_dump(exclude_none=True), None


def g_advance(compiled: CompiledLoop, state: EpisodeState) -> Blocked | None:
    """``G_advance``: the phase has a successor and its exit evidence ``R_z`` holds."""
    phase = compiled.phases[state.phase]
    if phase.next is None:
        return Blocked(BlockCode.no_successor, f"phase '{state.phase}' is left only by routes")
    check = unmet(phase.exit, state)
    if check is not None:
        blocked = blocked_by(check, state)
        return Blocked(BlockCode.exit_unmet, f"exit evidence of '{state.phase}': {blocked.detail}", blocked.evidence)
    return None


def g_finish(compiled: CompiledLoop, state: EpisodeState) -> Blocked | None:
    """``G_finish``: the finish gate (the paper's is always open; a loop may restrict it)."""
    if not compiled.phases[state.phase].finish_allowed:
        return Blocked(BlockCode.finish_not_allowed, f"FinishRun is not accepted in phase '{state.phase}'")
    return check_all(compiled.finish_requires, state)


def guard(
    compiled: CompiledLoop, state: EpisodeState, d: object, held: tuple[Decision, ...] = ()
) -> tuple[dict[str, Any] | None, Blocked | None]:
    """Dispatch a proposed decision to its guard. Returns (validated payload or {}, blocked).

    ``held``: the admissible set computed in this same state (same phase, same store generation), whose
    preconditions need not be checked twice; the checks that depend on the decision itself still run."""
    if isinstance(d, RunSkill):
        return g_skill(compiled, state, d, held)
    if isinstance(d, AdvanceStage):
        return {}, None if ADVANCE in held else g_advance(compiled, state)
    if isinstance(d, FinishRun):
        return {}, None if FINISH in held else g_finish(compiled, state)
    return None, Blocked(BlockCode.invalid_decision, f"not a decision: {d!r}")


def admissible(compiled: CompiledLoop, state: EpisodeState) -> tuple[Decision, ...]:
    """``A_t``: the skills of the current phase whose contract holds now, AdvanceStage, FinishRun."""
    phase = compiled.phases[state.phase]
    skills = compiled.skills
    out: list[Decision] = [run_skill(name) for name in phase.skills if skill_unmet(skills[name], state) is None]
    if phase.next is not None and unmet(phase.exit, state) is None:  # g_advance, without building its refusal
        out.append(ADVANCE)
    if phase.finish_allowed and unmet(compiled.finish_requires, state) is None:  # g_finish, likewise
        out.append(FINISH)
    return tuple(out)


#: The payload-free decisions of an admissible set, made once (they are immutable).
run_skill = functools.cache(RunSkill)
ADVANCE, FINISH = AdvanceStage(), FinishRun()


def r_act(chunk: ActionChunk, spec: ActionSpec, max_horizon: int, state: EpisodeState, chunk_kind: str, env_steps: int) -> Blocked | None:
    """``R_act``: 0 < H ≤ H_max, matches the action schema, fresh w.r.t. subgoal and observation, finite, in bounds."""
    a = chunk.actions
    if not isinstance(a, np.ndarray) or a.ndim != 1 + len(spec.shape):
        return Blocked(BlockCode.chunk_schema, f"chunk must be an array of shape (H, {', '.join(map(str, spec.shape))})")
    if not 0 < a.shape[0] <= max_horizon:
        return Blocked(BlockCode.chunk_horizon, f"H={a.shape[0]} outside 0 < H <= {max_horizon}")
    if tuple(a.shape[1:]) != tuple(spec.shape) or a.dtype.kind != "f" or chunk.action_type != spec.action_type:
        return Blocked(
            BlockCode.chunk_schema,
            f"chunk {a.dtype}{list(a.shape)} '{chunk.action_type}' does not match {spec.action_type} {list(spec.shape)}",
        )
    stale = _stale_context(chunk, state, chunk_kind, env_steps)
    if stale:
        return Blocked(BlockCode.chunk_stale, stale)
    return check_values(a, spec)


def check_values(a: np.ndarray, spec: ActionSpec) -> Blocked | None:
    """``R_act``'s numbers: every value finite and within the bounds (± ``BOUNDS_EPS``)."""
    if not np.isfinite(a).all():
        return Blocked(BlockCode.chunk_nonfinite, f"{int((~np.isfinite(a)).sum())} non-finite values")
    if (a < spec.minimum - BOUNDS_EPS).any() or (a > spec.maximum + BOUNDS_EPS).any():
        return Blocked(BlockCode.chunk_bounds, "values outside the action bounds")
    return None


def _stale_context(chunk: ActionChunk, state: EpisodeState, chunk_kind: str, env_steps: int) -> str:
    """Why the chunk is not tied to the current context ('' if it is).

    ``η`` comes from the request the actor was given, not from the store when the reply arrived: a reply to
    another request, or to a request built from versions that have changed since, is stale.
    """
    if chunk.answers != chunk.request_id:
        return f"the reply answers request {chunk.answers}, not request {chunk.request_id} (a late or cached reply)"
    store = state.store
    art = store.get(chunk_kind)
    if art is None or art.value is not chunk or not store.is_fresh(chunk_kind):
        return f"the chunk is not the current fresh '{chunk_kind}'"
    needed = store.dag.depends_on.get(chunk_kind, ())
    given = {kind for kind, _, _ in chunk.context}
    missing = [k for k in needed if k not in given]
    if missing:
        return f"the request carried no version of {missing}"
    for kind, version, stamp in chunk.context:
        if store.version(kind) != version or not store.is_fresh(kind):
            return f"'{kind}' changed or went stale since the request was built (version {version}, now {store.version(kind)})"
        if kind in store.dag.volatile:
            now = stamp_of(store.value(kind))
            if stamp != now or (now is not None and now != env_steps):
                return f"'{kind}' in the request was captured at env step {stamp}, the env is at {env_steps}"
    return ""
