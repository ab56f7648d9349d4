"""The viz package has no import circle: its modules import each other one way only."""

from __future__ import annotations

import ast
from pathlib import Path

import arm5_pin.viz

VIZ = Path(arm5_pin.viz.__file__).parent


def _imports(path: Path) -> set[str]:
    """The viz modules that ``path`` imports, at the top or inside a function."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            if node.module:
                out.add(node.module.split(".")[0])
            else:
                out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("arm5_pin.viz."):
            out.add(node.module.split(".")[2])
    return out


def _graph() -> dict[str, set[str]]:
    return {p.stem: _imports(p) for p in VIZ.glob("*.py") if p.stem != "__init__"}


def find_circle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import circle of ``graph`` (module -> imported modules), or None."""
    done: set[str] = set()

    def visit(name: str, stack: tuple[str, ...]) -> list[str] | None:
        if name in stack:
            return [*stack[stack.index(name) :], name]
        if name in done:
            return None
        for dep in sorted(graph.get(name, ())):
            found = visit(dep, (*stack, name))
            if found:
                return found
        done.add(name)
        return None

    for name in sorted(graph):
        found = visit(name, ())
        if found:
            return found
    return None


def test_viz_imports_run_one_way() -> None:
    graph = _graph()
    assert {"viewer", "browser", "render"} <= graph.keys()
    assert find_circle(graph) is None


def test_browser_knows_pages_not_the_viewer() -> None:
    assert "viewer" not in _imports(VIZ / "browser.py")
    assert "render" not in _imports(VIZ / "browser.py")
    assert "viewer" in _imports(VIZ / "render.py")


def test_the_circle_search_finds_circles() -> None:
    assert find_circle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_circle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None
