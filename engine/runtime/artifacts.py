"""The artifact store ``M_t``: typed, versioned values with provenance and automatic invalidation.

An artifact records which versions of its declared dependencies it was computed from. It is *fresh* iff
every dependency still has that version and was itself computed from current versions, transitively —
so a new observation makes grounding, world state, readiness, the action chunk… stale at once, and only
what depends on it. Nothing is ever marked stale by hand: freshness is derived.

A *volatile* kind describes the physical world (an observation): once an action chunk has executed after
it was written, it is stale itself. That staleness does not propagate by itself — what was computed from
the observation stays consistent with it — but every skill that reads the observation must then wait for
a new one, and a new one makes all its dependents stale by version.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any, NamedTuple

from engine.errors import EskError


class Artifact(NamedTuple):
    """One version of an artifact kind and where it came from (immutable; a tuple, made on every store write:
    ~6x cheaper to build than a frozen dataclass)."""

    kind: str
    version: int
    value: Any
    producer: str
    step: int
    deps: tuple[tuple[str, int], ...]
    world: int  # world version at write time (only checked for volatile kinds)

    def provenance(self) -> dict[str, Any]:
        """Producer, loop step and dependency versions, as JSON."""
        return {"producer": self.producer, "step": self.step, "deps": dict(self.deps)}


def stamp_of(value: Any) -> int | None:
    """The env step a value was captured at (``value.step`` or ``value["step"]``), if it carries one."""
    stamp = value.get("step") if isinstance(value, dict) else getattr(value, "step", None)
    return stamp if isinstance(stamp, int) else None


class ArtifactDag:
    """The declared ``depends_on`` graph, with transitive dependents precomputed."""

    def __init__(self, depends_on: Mapping[str, Iterable[str]], volatile: Iterable[str] = ()) -> None:
        self.depends_on: dict[str, tuple[str, ...]] = {k: tuple(v) for k, v in depends_on.items()}
        self.volatile = frozenset(volatile)
        self.dependents = {k: self._closure(k) for k in self.depends_on}

    def _closure(self, kind: str) -> tuple[str, ...]:
        out: list[str] = []
        frontier = [kind]
        while frontier:
            current = frontier.pop()
            for other, deps in self.depends_on.items():
                if current in deps and other not in out:
                    out.append(other)
                    frontier.append(other)
        return tuple(sorted(out))

    @property
    def kinds(self) -> tuple[str, ...]:
        """All declared kinds."""
        return tuple(self.depends_on)


class ArtifactStore:
    """Current version of every artifact kind, with freshness derived from provenance."""

    def __init__(self, dag: ArtifactDag) -> None:
        self.dag = dag
        self._current: dict[str, Artifact] = {}
        self._versions: dict[str, int] = dict.fromkeys(dag.kinds, 0)
        self._consistent_cache: dict[str, bool] = {}
        self._fresh_cache: dict[str, bool] = {}
        self.world = 0
        self.generation = 0  # bumped by every change: equal generations, same freshness everywhere
        self.world_at: int | None = None  # env step of the last physical change

    def write(self, kind: str, value: Any, producer: str, step: int) -> Artifact:
        """Store a new version of ``kind``, recording the versions of its dependencies now."""
        if kind not in self._versions:
            raise EskError(f"artifact kind '{kind}' is not declared in loop.artifacts")
        deps = tuple((d, self._current[d].version if d in self._current else 0) for d in self.dag.depends_on[kind])
        self._versions[kind] += 1
        art = Artifact(kind, self._versions[kind], value, producer, step, deps, self.world)
        self._current[kind] = art
        self._forget(kind)
        return art

    def restore(self, art: Artifact) -> None:
        """Put back an artifact exactly as recorded (used when replaying a trace)."""
        self._current[art.kind] = art
        self._versions[art.kind] = art.version
        if art.world > self.world:
            self.world = art.world
            for kind in self.dag.volatile:
                self._fresh_cache.pop(kind, None)
        self._forget(art.kind)

    def discard(self, kind: str) -> None:
        """Remove the current artifact of ``kind`` (its dependents go stale: their input is gone)."""
        if self._current.pop(kind, None) is not None:
            self._forget(kind)

    def world_changed(self, at: int | None = None) -> None:
        """The world changed (a chunk ran, ending at env step ``at``): volatile artifacts from before are stale."""
        self.world += 1
        self.world_at = at
        for kind in self.dag.volatile:  # only volatile kinds depend on the world; consistency is by version
            self._fresh_cache.pop(kind, None)
        self.generation += 1

    def _forget(self, kind: str) -> None:
        """Drop the cached freshness of ``kind`` and of what depends on it (nothing else can have changed)."""
        consistent, fresh = self._consistent_cache, self._fresh_cache
        consistent.pop(kind, None)
        fresh.pop(kind, None)
        for other in self.dag.dependents[kind]:
            consistent.pop(other, None)
            fresh.pop(other, None)
        self.generation += 1

    def get(self, kind: str) -> Artifact | None:
        """The current artifact of ``kind`` (fresh or not), or None."""
        return self._current.get(kind)

    def value(self, kind: str, default: Any = None) -> Any:
        """The current value of ``kind``, or ``default``."""
        art = self._current.get(kind)
        return default if art is None else art.value

    def version(self, kind: str) -> int:
        """Current version of ``kind`` (0: never written)."""
        art = self._current.get(kind)
        return 0 if art is None else art.version

    def has(self, kind: str) -> bool:
        """Whether an artifact of ``kind`` exists."""
        return kind in self._current

    def is_fresh(self, kind: str) -> bool:
        """Whether ``kind`` exists, is computed from current versions, and (if volatile) the world is unchanged."""
        cached = self._fresh_cache.get(kind)
        if cached is not None:
            return cached
        art = self._current.get(kind)
        fresh = art is not None and (kind not in self.dag.volatile or self._after_last_change(art)) and self._consistent(kind)
        self._fresh_cache[kind] = fresh
        return fresh

    def _after_last_change(self, art: Artifact) -> bool:
        """A volatile artifact is current iff captured after the last physical change (by its stamp, if any)."""
        stamp = stamp_of(art.value)
        if stamp is not None and self.world_at is not None:
            return stamp >= self.world_at
        return art.world == self.world

    def _consistent(self, kind: str) -> bool:
        """Every dependency still has the recorded version and is consistent itself (transitively)."""
        cached = self._consistent_cache.get(kind)
        if cached is not None:
            return cached
        ok = True
        for dep, version in self._current[kind].deps:
            current = self._current.get(dep)
            if current is None or current.version != version or not self._consistent(dep):
                ok = False
                break
        self._consistent_cache[kind] = ok
        return ok

    def fresh_kinds(self) -> frozenset[str]:
        """The kinds that exist and are fresh."""
        return frozenset(k for k in self._current if self.is_fresh(k))

    def kinds(self) -> tuple[str, ...]:
        """Kinds that currently have an artifact, in declaration order."""
        return tuple(k for k in self.dag.kinds if k in self._current)
