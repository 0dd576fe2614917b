"""The package's import graph: no circle, and no layer imports a higher one.

Every ``import`` and ``from ... import`` in ``src/sintercal`` counts, module level or inside a
function (a lazy import is still a dependency). ``from . import x`` of a submodule is an edge to
``x`` only: importing a package's submodule runs the package's ``__init__`` first, which is not a
circle of the code's making.
"""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "sintercal"

#: the rank of each top-level unit of the package: an import must go to an equal or lower rank
#: within a unit, and to a strictly lower one between units. The engine and the calibration share
#: a rank and never import each other: the filter calibrates any batch model.
RANK = {
    "__init__": 0, "errors": 0, "atomic": 0, "sources": 0,
    "centring": 1,
    "config": 2, "plausibility": 2,
    "optics": 3, "comparison": 3,
    "engine": 4, "calibration": 4,
    "io": 5, "export": 5,
    "scenes": 6,
    "problem": 7,
    "predictive": 8,
    "outputs": 9, "report": 9,
    "pipeline": 10, "commands": 10,
    "cli": 11,
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """``{module: modules of the package it imports}`` over every file of the package."""
    modules = {_module_name(p): p for p in PACKAGE.rglob("*.py") if "__pycache__" not in p.parts}
    graph = {}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[:len(package.split(".")) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                submodules = {f"{target}.{a.name}" for a in node.names} & modules.keys()
                edges |= submodules
                if len(submodules) < len(node.names) and target in modules:
                    edges.add(target)
            elif isinstance(node, ast.Import):
                edges |= {a.name for a in node.names} & modules.keys()
        graph[name] = edges - {name}
    return graph


def unit(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every circle a depth-first walk meets (empty: the graph is acyclic)."""
    state, found = {}, []

    def walk(node, path):
        state[node] = "open"
        path.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == "open":
                found.append(path[path.index(nxt):] + [nxt])
            elif nxt not in state:
                walk(nxt, path)
        path.pop()
        state[node] = "done"

    for node in sorted(graph):
        if node not in state:
            walk(node, [])
    return found


def test_the_walk_finds_a_circle_and_the_parser_sees_lazy_and_relative_imports():
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == [["a", "b", "c", "a"]]
    assert circles({"a": {"b"}, "b": set(), "c": {"a", "b"}}) == []
    graph = import_graph()
    scene = graph["sintercal.engine.scene"]
    assert {"sintercal.config.case", "sintercal.engine.layout"} <= scene  # from ..x / from . import x
    assert "sintercal.engine" not in scene  # a submodule's package is not an edge
    assert "sintercal.calibration.summary" in graph["sintercal.predictive"]  # inside a function

def test_no_import_circle_in_the_package():
    assert circles(import_graph()) == []


def test_every_unit_has_a_rank_and_no_unit_imports_a_higher_or_equal_one():
    graph = import_graph()
    units = {unit(m) for m in graph}
    assert units <= RANK.keys(), f"units without a rank: {sorted(units - RANK.keys())}"
    upward = sorted((m, t) for m, targets in graph.items() for t in targets
                    if unit(m) != unit(t) and RANK[unit(t)] >= RANK[unit(m)])
    assert upward == []


def test_the_engine_knows_nothing_of_calibration_and_calibration_nothing_of_the_engine():
    graph = import_graph()
    engine_side = {"engine", "optics", "scenes", "problem", "config"}
    for module, targets in graph.items():
        if unit(module) == "engine":
            assert not {unit(t) for t in targets} & {"calibration", "scenes", "problem", "io"}, module
        if unit(module) == "calibration":
            assert not {unit(t) for t in targets} & engine_side, module
