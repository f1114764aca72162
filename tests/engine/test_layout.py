"""The engine's layout: its import graph has no cycles, and the core names no upper layer."""

from __future__ import annotations

import ast
from pathlib import Path

from tests.helpers import imports_in

ROOT = Path(__file__).resolve().parents[2]
ENGINE = ROOT / "engine"
UPPER = ("skills", "phases", "policies", "envs", "learning", "remote", "conf")


def _module(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """Modules imported at module level (not under ``if TYPE_CHECKING:``, not inside functions)."""
    out: set[str] = set()
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.add(node.module)
    return out


def graph() -> dict[str, set[str]]:
    """engine module -> the engine modules it imports at load time."""
    modules = {_module(p): p for p in ENGINE.rglob("*.py")}
    edges: dict[str, set[str]] = {}
    for name, path in modules.items():
        deps = set()
        for imported in _imports(path):
            # "from engine.runtime.x import y" depends on engine.runtime.x (or the package, if y is a module)
            while imported and imported not in modules:
                imported = imported.rpartition(".")[0]
            if imported and imported != name and imported != "engine":
                deps.add(imported)
        edges[name] = deps
    return edges


def find_cycle(edges: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(edges):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_engine_import_graph_has_no_cycles() -> None:
    edges = graph()
    assert len(edges) > 20  # the walk found the engine
    assert find_cycle(edges) is None, " -> ".join(find_cycle(edges) or [])


def test_the_cycle_finder_finds_one() -> None:
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_the_engine_names_no_upper_layer() -> None:
    for path, names in imports_in("engine"):
        bad = [n for n in names if n.split(".")[0] in UPPER]
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


def test_the_public_api_lists_what_it_exports_and_each_name_loads() -> None:
    import engine

    assert sorted(engine.__all__) == sorted(engine._EXPORTS)
    for name in engine.__all__:
        assert getattr(engine, name) is not None
