"""Success predicates of authored tasks: a small composable tree parsed from YAML, evaluated on a
:class:`~envs.world.WorldState` (plain numpy, no MuJoCo).

Leaves: ``in_region: [obj, region]``, ``on_top_of: [a, b]``, ``lifted: {object, height}``,
``near: {object, to, within}``, ``held: obj``, ``visited: [obj, region]`` (true once the object has been
in the region at any step of the episode). Combinators: ``all: [...]``, ``any: [...]``, ``not: ...``.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from engine.errors import ConfigError, did_you_mean
from engine.lazy import np

#: Every leaf predicate, its arguments and meaning (the reference page lists these).
PREDICATE_DOCS = {
    "in_region": "`in_region: [object, region]` — the object's centre is inside the region (a region, bin, remembered place or alias)",
    "on_top_of": "`on_top_of: [top, bottom]` — top rests on bottom: centre over its footprint, within 12 mm of its top face",
    "lifted": "`lifted: {object, height: 0.1}` — the object's bottom is `height` m above where it started",
    "near": "`near: {object, to, within: 0.05}` — the object's centre is within `within` m of `to` (an object or a place)",
    "held": "`held: object` — the hand holds the object",
    "visited": "`visited: [object, region]` — the object has been in the region at some step of the episode",
}
_LEAVES = tuple(PREDICATE_DOCS)
_COMBINATORS = ("all", "any", "not")
#: How far (m) a top object's bottom may sit from the supporting object's top and still be "on" it.
_ON_TOP_GAP = 0.012


@dataclass(frozen=True)
class Predicate:
    """One node of a success tree; ``evaluate`` reads only the world snapshot."""

    op: str
    args: tuple[Any, ...] = ()
    children: tuple[Predicate, ...] = ()

    def evaluate(self, world: Any) -> bool:
        """Whether the predicate holds in ``world``."""
        return bool(_EVAL[self.op](self, world))

    def leaves(self) -> Iterator[Predicate]:
        """Every leaf below (and including) this node."""
        if self.op in _COMBINATORS:
            for child in self.children:
                yield from child.leaves()
        else:
            yield self


def parse(node: Any, path: str, names: Mapping[str, str]) -> Predicate:
    """Parse a YAML predicate tree; unknown operators or names raise :class:`ConfigError` at ``path``."""
    if not isinstance(node, Mapping) or len(node) != 1:
        raise ConfigError(
            path, "a predicate is a mapping with exactly one key", value=node, hint=f"operators: {', '.join(_LEAVES + _COMBINATORS)}"
        )
    ((op, arg),) = node.items()
    op = str(op)
    if op in ("all", "any"):
        if not isinstance(arg, (list, tuple)) or not arg:
            raise ConfigError(f"{path}.{op}", "needs a non-empty list of predicates", value=arg)
        return Predicate(op, children=tuple(parse(c, f"{path}.{op}[{i}]", names) for i, c in enumerate(arg)))
    if op == "not":
        return Predicate(op, children=(parse(arg, f"{path}.not", names),))
    if op not in _LEAVES:
        close = did_you_mean(op, _LEAVES + _COMBINATORS)
        raise ConfigError(path, f"unknown predicate '{op}'", value=op, hint=close or f"operators: {', '.join(_LEAVES + _COMBINATORS)}")
    return _parse_leaf(op, arg, f"{path}.{op}", names)


def _parse_leaf(op: str, arg: Any, path: str, names: Mapping[str, str]) -> Predicate:
    objects = {n for n, k in names.items() if k in ("prop", "fixed")}
    places = {n for n, k in names.items() if k in ("region", "container", "place", "alias")}
    if op == "held":
        _name(arg, objects, path, "prop")
        return Predicate(op, (arg,))
    if op == "lifted":
        arg = _mapping(arg, path, ("object", "height"), {"height": 0.1})
        _name(arg["object"], objects, f"{path}.object", "prop")
        return Predicate(op, (arg["object"], _positive(arg["height"], f"{path}.height")))
    if op == "near":
        arg = _mapping(arg, path, ("object", "to", "within"), {"within": 0.05})
        _name(arg["object"], objects, f"{path}.object", "prop")
        _name(arg["to"], objects | places, f"{path}.to", "name")
        return Predicate(op, (arg["object"], arg["to"], _positive(arg["within"], f"{path}.within")))
    if not isinstance(arg, (list, tuple)) or len(arg) != 2:
        raise ConfigError(path, "needs a list of two names", value=arg, hint=f"e.g. {op}: [box, zone]")
    _name(arg[0], objects, f"{path}[0]", "prop")
    _name(arg[1], objects if op == "on_top_of" else places, f"{path}[1]", "prop" if op == "on_top_of" else "region")
    return Predicate(op, (arg[0], arg[1]))


def _mapping(arg: Any, path: str, keys: tuple[str, ...], defaults: dict[str, Any]) -> dict[str, Any]:
    if not isinstance(arg, Mapping):
        required = [k for k in keys if k not in defaults]
        optional = ", ".join(f"{k} (default {v})" for k, v in defaults.items())
        raise ConfigError(
            path, f"needs a mapping with keys {', '.join(required)}" + (f"; optional: {optional}" if optional else ""), value=arg
        )
    for key in arg:
        if key not in keys:
            raise ConfigError(f"{path}.{key}", f"unknown key '{key}'", value=key, hint=did_you_mean(key, keys))
    out = {**defaults, **dict(arg)}
    for key in keys:
        if key not in out:
            raise ConfigError(f"{path}.{key}", "required key is missing", hint=f"keys: {', '.join(keys)}")
    return out


def _positive(value: Any, path: str) -> float:
    """A tolerance or height: a finite number above zero."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = float("nan")
    if isinstance(value, bool) or not np.isfinite(number) or number <= 0:
        raise ConfigError(path, "must be a finite number above zero", value=value, hint=f"e.g. {path.rsplit('.', 1)[-1]}: 0.05")
    return number


def _name(name: Any, choices: set[str], path: str, kind: str) -> None:
    if not isinstance(name, str) or name not in choices:
        close = did_you_mean(str(name), choices)
        known = f"known: {', '.join(sorted(choices))}"
        raise ConfigError(path, f"unknown {kind} '{name}'", value=name, hint=f"{close} {known}" if close else known)


def in_region(world: Any, obj: str, region: str) -> bool:
    """Whether the object's centre lies inside the (alias-resolved) region."""
    return world.regions[world.resolve(region)].contains(world.objects[obj].pos)


def on_top_of(world: Any, top: str, bottom: str) -> bool:
    """Whether ``top`` rests on ``bottom``: above its top face, centre over its footprint."""
    a, b = world.objects[top], world.objects[bottom]
    over = np.all(np.abs(a.pos[:2] - b.pos[:2]) <= b.half[:2])
    return bool(over and abs(a.bottom - b.top) <= _ON_TOP_GAP)


def _near(world: Any, obj: str, to: str, within: float) -> bool:
    target = world.place_of(to)
    centre = target.pos if hasattr(target, "pos") else target.center
    return bool(np.linalg.norm(world.objects[obj].pos - centre) <= within)


def _lifted(world: Any, obj: str, height: float) -> bool:
    start = world.initial.get(obj, world.objects[obj])
    return world.objects[obj].bottom >= start.bottom + height


def _visited(world: Any, obj: str, region: str) -> bool:
    return ("visited", obj, world.resolve(region)) in world.latched or in_region(world, obj, region)


_EVAL = {
    "all": lambda p, w: all(c.evaluate(w) for c in p.children),
    "any": lambda p, w: any(c.evaluate(w) for c in p.children),
    "not": lambda p, w: not p.children[0].evaluate(w),
    "in_region": lambda p, w: in_region(w, *p.args),
    "on_top_of": lambda p, w: on_top_of(w, *p.args),
    "lifted": lambda p, w: _lifted(w, *p.args),
    "near": lambda p, w: _near(w, *p.args),
    "held": lambda p, w: w.held == p.args[0],
    "visited": lambda p, w: _visited(w, *p.args),
}
