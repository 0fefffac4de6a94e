"""No import circles in wired: every module's imports, read from the source, form no cycle.

A circle hidden behind ``if TYPE_CHECKING:`` is still a circle: the two modules cannot be
read, tested or moved apart, only the interpreter is spared. So every import counts here,
those under ``TYPE_CHECKING`` and those inside functions too; depend on a small Protocol
instead. ``from package import name`` counts as an import of the submodule when ``name`` is
one, else of the package (its ``__init__``), as import-linter reads it.
"""

from __future__ import annotations

import ast
from collections.abc import Iterable, Mapping
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2] / "wired"


def module_name(path: Path, root: Path) -> str:
    """The dotted name of the module at ``path`` under the package folder ``root``."""
    parts = [root.name, *path.relative_to(root).with_suffix("").parts]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported(tree: ast.AST, name: str, is_package: bool, known: set[str]) -> set[str]:
    """The modules of ``known`` that the module ``name`` (its ``tree``) imports, anywhere."""
    found: set[str] = set()
    package = name if is_package else name.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                source = ".".join([*base, *([node.module] if node.module else [])])
            else:
                source = node.module or ""
            targets = [
                f"{source}.{alias.name}" if f"{source}.{alias.name}" in known else source
                for alias in node.names
            ]
        else:
            continue
        for target in targets:
            # ``import a.b.c`` of a module we do not know (a name inside it): its nearest module.
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def import_graph(root: Path) -> dict[str, set[str]]:
    """Module name -> the modules of the same tree it imports."""
    paths = {module_name(path, root): path for path in sorted(root.rglob("*.py"))}
    known = set(paths)
    return {
        name: imported(
            ast.parse(path.read_text(encoding="utf-8")), name, path.name == "__init__.py", known
        )
        for name, path in paths.items()
    }


def cycles(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """One circle per knot, as ``[a, b, ..., a]``: a path one can read and cut.

    The shortest circle through the knot's first module (breadth-first) names it.
    """
    return sorted(shortest_circle(graph, knot) for knot in knots(graph))


def knots(graph: Mapping[str, Iterable[str]]) -> list[list[str]]:
    """The groups of modules that each import one another, directly or not (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    groups: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in sorted(graph.get(node, ())):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            group = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                group.append(member)
                if member == node:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return groups


def shortest_circle(graph: Mapping[str, Iterable[str]], group: list[str]) -> list[str]:
    """The shortest path from ``group[0]`` back to itself, inside ``group``."""
    start, members = group[0], set(group)
    came_from: dict[str, str] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for other in sorted(graph.get(node, ())):
                if other not in members:
                    continue
                if other == start:
                    path = [node]
                    while path[-1] != start:
                        path.append(came_from[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if other not in came_from:
                    came_from[other] = node
                    following.append(other)
        frontier = following
    raise AssertionError(f"{group} is not a cycle")  # pragma: no cover


def describe(circle: list[str], graph: Mapping[str, Iterable[str]]) -> str:
    """``a -> b -> a``, and the other modules caught in the same knot, if any."""
    [knot] = [group for group in knots(graph) if circle[0] in group]
    others = sorted(set(knot) - set(circle))
    return " -> ".join(circle) + (f" (with {', '.join(others)})" if others else "")


def test_wired_has_no_import_cycle() -> None:
    """No module of wired imports, directly or through others, a module that imports it."""
    graph = import_graph(ROOT)
    found = [describe(circle, graph) for circle in cycles(graph)]
    assert found == [], "import circles:\n  " + "\n  ".join(found)


def test_a_circle_behind_type_checking_is_found(tmp_path: Path) -> None:
    """Two modules importing each other, one only under TYPE_CHECKING, are named as a circle."""
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "host.py").write_text("from pkg import methods\n")
    (package / "methods.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg.host import Host\n"
    )
    (package / "free.py").write_text("from pkg.methods import x\nfrom . import host\n")
    assert cycles(import_graph(package)) == [["pkg.host", "pkg.methods", "pkg.host"]]


def test_a_relative_and_a_lazy_import_close_a_circle(tmp_path: Path) -> None:
    """``from . import b`` at the top and ``import pkg.a`` inside a function make a circle."""
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from . import b\n")
    (package / "b.py").write_text("def later():\n    import pkg.a\n")
    assert cycles(import_graph(package)) == [["pkg.a", "pkg.b", "pkg.a"]]
