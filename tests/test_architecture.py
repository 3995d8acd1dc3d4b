"""The package's dependency arrows, read from its imports (ast): one way, no cycles.

The layers run model -> planning -> feasibility -> control -> sim -> experiments -> cli (a
layer imports only from the layers before it, and from the base modules errors, atomic,
paths, validation and native), and nothing in pinhop imports the visualisation (viz / pinhop_viz).
Every import counts, at module level or inside a function, so a lazy import cannot hide an
upward arrow or a cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "pinhop"
#: Layer of each top-level part of pinhop (a lower number may not import a higher one).
LAYERS = {
    "errors": 0, "atomic": 0, "paths": 0, "options": 0, "deprecation": 0, "version": 0,
    "validation": 0, "native": 0,
    "model": 1, "planning": 2, "feasibility": 3, "control": 4, "sim": 5, "experiments": 6,
    "calibrate": 6, "cli": 7, "__main__": 8, "__init__": 8,
}
FORBIDDEN_ROOTS = ("viz", "pinhop_viz")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path, name: str) -> set[str]:
    tree = ast.parse(path.read_text(), str(path))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            found.add(module)
            # "from pinhop.sim import native": the submodule is what is imported
            for alias in node.names:
                found.add(f"{module}.{alias.name}")
    return found


def _graph() -> dict[str, set[str]]:
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in modules.items():
        targets = set()
        for imported in _imports(path, name):
            # the longest known module the import names
            parts = imported.split(".")
            while parts and ".".join(parts) not in modules:
                parts.pop()
            if parts and ".".join(parts) != name:
                targets.add(".".join(parts))
        graph[name] = targets
    return graph


def _layer(module: str) -> int:
    parts = module.split(".")
    key = parts[1] if len(parts) > 1 else "__init__"
    return LAYERS[key]


def test_every_part_of_the_package_has_a_layer():
    for module in _graph():
        _layer(module)  # KeyError: a new top-level part needs its place in LAYERS


def test_no_arrow_runs_upwards():
    upward = []
    for module, targets in _graph().items():
        for target in targets:
            if _layer(target) > _layer(module):
                upward.append(f"{module} -> {target}")
    assert not upward, upward


def test_nothing_in_pinhop_imports_the_visualisation():
    offenders = []
    for path in PACKAGE.rglob("*.py"):
        name = _module_name(path)
        for imported in _imports(path, name):
            if imported.split(".")[0] in FORBIDDEN_ROOTS:
                offenders.append(f"{name} -> {imported}")
    assert not offenders, offenders


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    counter = [0]

    def visit(node: str) -> None:
        index[node] = low[node] = counter[0]
        counter[0] += 1
        stack.append(node)
        on_stack.add(node)
        for succ in graph.get(node, ()):
            if succ not in index:
                visit(succ)
                low[node] = min(low[node], low[succ])
            elif succ in on_stack:
                low[node] = min(low[node], index[succ])
        if low[node] == index[node]:
            component = []
            while True:
                top = stack.pop()
                on_stack.discard(top)
                component.append(top)
                if top == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in graph:
        if node not in index:
            visit(node)
    return found


def test_no_import_cycles():
    assert _cycles(_graph()) == []


@pytest.mark.parametrize(
    ("graph", "expected"),
    [({"a": {"b"}, "b": {"a"}}, [["a", "b"]]), ({"a": {"b"}, "b": set()}, [])],
)
def test_the_cycle_finder_finds_cycles(graph, expected):
    assert _cycles(graph) == expected


def test_the_checks_see_the_known_arrows():
    graph = _graph()
    # a sanity check that the import reading works at all
    assert "pinhop.sim.native" in graph["pinhop.sim.backends.compiled"]
    assert "pinhop.control.interface" in graph["pinhop.sim.backends.compiled"]
