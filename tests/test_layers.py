"""The package's import graph: no cycles, and no layer imports a higher one.

Every module of the package is parsed with ``ast``; every import it makes (at the top, inside
functions, under ``TYPE_CHECKING``, absolute or relative) is resolved to the package module it
names.  The layers, lowest first: the root (``__init__``, ``constants``), ``identification``,
``envs``, ``baselines``, ``agents``, ``cli``.
"""

import ast
from pathlib import Path

import pytest

import kinexplore

ROOT = Path(kinexplore.__file__).resolve().parent
PACKAGE = "kinexplore"
LAYERS = ("identification", "envs", "baselines", "agents", "cli")
"""The subpackages, lowest first; the root modules sit below all of them."""
SKIPPED = {"tests", "benchmarks", "examples", "docs", "build"}
REGISTRATION = (PACKAGE, f"{PACKAGE}.envs")
"""The one import that runs upward: importing the package registers its environments with
Gymnasium (the root ``__init__`` imports ``envs``, whose own import loads nothing heavy)."""


def module_files() -> dict[str, Path]:
    """Every module of the package by dotted name (a package by its ``__init__``; a compiled
    extension by its ``.pyi`` stub, which imports nothing of ours)."""
    modules = {}
    for path in sorted([*ROOT.rglob("*.py"), *ROOT.rglob("*.pyi")]):
        parts = path.relative_to(ROOT).with_suffix("").parts
        if parts[0] in SKIPPED or parts[0].startswith("."):
            continue
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join((PACKAGE, *parts))] = path
    return modules


def imported_modules(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The package modules that module ``name`` imports anywhere in its source."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    found = set()

    def resolve(target: str) -> None:
        # The longest prefix of the target that is a module of the package.
        parts = target.split(".")
        for end in range(len(parts), 0, -1):
            candidate = ".".join(parts[:end])
            if candidate in modules:
                found.add(candidate)
                return

    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                resolve(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - (node.level - 1)]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module or ""
            if not stem.startswith(PACKAGE):
                continue
            for alias in node.names:  # ``from pkg import module`` names a module
                if f"{stem}.{alias.name}" in modules:
                    found.add(f"{stem}.{alias.name}")
                else:
                    resolve(stem)
    found.discard(name)
    return found


def import_graph() -> dict[str, set[str]]:
    modules = module_files()
    return {name: imported_modules(name, path, modules) for name, path in modules.items()}


def layer(name: str) -> int:
    """0 for the root modules, then 1 + the index of the subpackage in LAYERS."""
    parts = name.split(".")
    if len(parts) > 1 and parts[1] in LAYERS:
        return 1 + LAYERS.index(parts[1])
    return 0


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_the_graph_sees_every_kind_of_import():
    graph = import_graph()
    assert all(layer(name) < len(LAYERS) + 1 for name in graph)
    assert {f"{PACKAGE}.{sub}" for sub in LAYERS} <= graph.keys()
    # relative, absolute and inside-function imports all count
    assert f"{PACKAGE}.identification.chain" in graph[f"{PACKAGE}.envs.linkage_env"]
    assert f"{PACKAGE}.envs.registration" in graph[f"{PACKAGE}.cli.evaluate"]


def test_no_import_cycles():
    assert cycles(import_graph()) == []


def test_no_layer_imports_a_higher_one():
    upward = sorted((name, target) for name, targets in import_graph().items()
                    for target in targets if layer(target) > layer(name))
    assert upward == [REGISTRATION]


@pytest.mark.parametrize("graph, expected", [
    ({"a": {"b"}, "b": {"a"}, "c": set()}, [["a", "b"]]),
    ({"a": {"b"}, "b": {"c"}, "c": {"a"}}, [["a", "b", "c"]]),
    ({"a": {"b"}, "b": set()}, []),
])
def test_the_cycle_finder_finds_cycles(graph, expected):
    assert cycles(graph) == expected


MAX_MODULE_LINES = 500
"""Longest a module of the package may be: a file has one job, and a longer one has two."""


def test_no_module_is_longer_than_the_limit():
    lengths = {name: len(path.read_text(encoding="utf-8").splitlines())
               for name, path in module_files().items()}
    assert len(lengths) > 50  # it sees the package
    assert {n: k for n, k in lengths.items() if k > MAX_MODULE_LINES} == {}
