"""The import graph of the project's packages, read from source with :mod:`ast`.

Every module file under the given package folders is a node; an edge ``a -> b`` is an
import in ``a`` — at module level or inside a function, ``import``, ``from … import``
(relative ones resolved against ``a``'s package) or ``importlib.import_module`` /
``__import__`` with a literal name — of a module ``b`` of the same packages. ``from p
import name`` is an edge to ``p.name`` where that is a module, else to ``p``. Importing
``a.b.c`` also runs ``a/__init__`` and ``a/b/__init__``, but an edge to those parents is
not drawn: every submodule would then close a circle with a package ``__init__`` that
re-exports it, which Python handles (the parent is initialised first).
"""
from __future__ import annotations

import ast
from pathlib import Path
from typing import Dict, Iterable, List, NamedTuple, Optional, Sequence, Tuple


class Edge(NamedTuple):
    """``importer`` imports ``imported`` at ``line`` of ``path``."""

    importer: str
    imported: str
    path: Path
    line: int


def module_files(package_dirs: Iterable[Path]) -> Dict[str, Path]:
    """Dotted module name → file, for every ``*.py`` under each package folder."""
    modules = {}
    for package_dir in package_dirs:
        for path in sorted(package_dir.rglob("*.py")):
            parts = path.relative_to(package_dir.parent).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            modules[name] = path
    return modules


def _package_of(name: str, path: Path) -> str:
    """The package a module's relative imports are resolved against."""
    return name if path.name == "__init__.py" else name.rpartition(".")[0]


def _resolve_relative(package: str, level: int, module: Optional[str]) -> str:
    base = package.split(".")
    if level > 1:
        base = base[:len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def _literal_import_call(node: ast.Call) -> Optional[str]:
    """The module named by ``importlib.import_module("…")`` or ``__import__("…")``."""
    func = node.func
    called = func.attr if isinstance(func, ast.Attribute) else func.id if isinstance(func, ast.Name) else None
    if called not in ("import_module", "__import__") or not node.args:
        return None
    first = node.args[0]
    return first.value if isinstance(first, ast.Constant) and isinstance(first.value, str) else None


def import_edges(modules: Dict[str, Path]) -> List[Edge]:
    """Every import between ``modules`` (see the module docstring)."""
    edges = []
    for name, path in modules.items():
        package = _package_of(name, path)
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), filename=str(path))):
            targets: List[str] = []
            if isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom):
                source = _resolve_relative(package, node.level, node.module) if node.level else node.module
                for alias in node.names:
                    submodule = f"{source}.{alias.name}"
                    targets.append(submodule if submodule in modules else source)
            elif isinstance(node, ast.Call):
                literal = _literal_import_call(node)
                targets = [literal] if literal else []
            for target in targets:
                # ``import a.b.c`` names a.b.c; the longest known prefix is the module run.
                while target and target not in modules:
                    target = target.rpartition(".")[0]
                if target and target != name:
                    edges.append(Edge(name, target, path, node.lineno))
    return edges


def find_cycles(edges: Sequence[Edge]) -> List[List[Edge]]:
    """One circle of imports per strongly connected group of modules (Tarjan's
    algorithm), each as the edges that close it, in order; ``[]`` if there is none."""
    graph: Dict[str, List[Edge]] = {}
    for edge in edges:
        graph.setdefault(edge.importer, []).append(edge)
        graph.setdefault(edge.imported, [])
    index: Dict[str, int] = {}
    low: Dict[str, int] = {}
    stack: List[str] = []
    on_stack = set()
    groups: List[List[str]] = []

    def connect(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for edge in graph[node]:
            if edge.imported not in index:
                connect(edge.imported)
                low[node] = min(low[node], low[edge.imported])
            elif edge.imported in on_stack:
                low[node] = min(low[node], index[edge.imported])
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
            connect(node)
    return [_circle_in(sorted(group)[0], set(group), graph) for group in sorted(groups)]


def _circle_in(start: str, group: set, graph: Dict[str, List[Edge]]) -> List[Edge]:
    """The shortest circle of edges inside ``group`` through ``start`` (breadth first)."""
    previous: Dict[str, Tuple[str, Edge]] = {}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for edge in graph[node]:
                if edge.imported not in group:
                    continue
                if edge.imported == start:
                    path = [edge]
                    while node != start:
                        node, back = previous[node]
                        path.append(back)
                    return path[::-1]
                if edge.imported not in previous:
                    previous[edge.imported] = (node, edge)
                    following.append(edge.imported)
        frontier = following
    raise AssertionError(f"no circle through {start}")  # a strongly connected group always has one


def describe(circle: Sequence[Edge], root: Path) -> str:
    """``a (a.py:3) -> b (b.py:7) -> a``: each import with where it is written."""
    steps = [f"{edge.importer} ({edge.path.relative_to(root)}:{edge.line})" for edge in circle]
    return " -> ".join(steps + [circle[0].importer])
