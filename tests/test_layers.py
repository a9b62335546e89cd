"""The import graph is the data flow: no cycles, and the layers of docs/layers.md hold."""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "cellbrain"
APPLICATIONS = ("cellbrain.cli", "cellbrain.gym", "cellbrain.sim", "cellbrain.sweep")  # may run the simulator


def _modules() -> dict[str, Path]:
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _graph() -> dict[str, set[str]]:
    """Module -> the cellbrain modules it imports (also inside functions; not for type checking)."""
    modules = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        typing_only = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
                typing_only |= {id(n) for n in ast.walk(node)}
        package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        edges = set()
        for node in ast.walk(tree):
            if id(node) in typing_only or not isinstance(node, ast.ImportFrom | ast.Import):
                continue
            if isinstance(node, ast.Import):
                edges |= {a.name for a in node.names}
                continue
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            for alias in node.names:
                sub = f"{module}.{alias.name}"
                edges.add(sub if sub in modules else module)
        graph[name] = {e for e in edges if e in modules and e != name}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_there_is_no_import_cycle():
    assert _cycles(_graph()) == []


def test_the_core_never_imports_the_simulator():
    graph = _graph()
    offenders = {
        m: sorted(e for e in edges if e.startswith("cellbrain.sim"))
        for m, edges in graph.items()
        if not m.startswith(APPLICATIONS)
    }
    assert {m: e for m, e in offenders.items() if e} == {}


def test_each_layer_imports_only_below_it():
    graph = _graph()
    assert "cellbrain.statemachine" not in graph["cellbrain.memory"]  # memory reads events
    assert "cellbrain.engine" not in graph["cellbrain.statemachine"]  # the machine fills a snapshot
    assert not any(
        e == "cellbrain.engine" for m in graph if m.startswith("cellbrain.policies") for e in graph[m]
    )
    assert "cellbrain.sim.layout" not in graph["cellbrain.workspace"]


def test_the_checker_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_camera_perception_reaches_nothing_of_the_simulator():
    """Frames from any source: the vision pipeline and its sources import no simulator module,
    directly or through others, and importing them loads no pybullet."""
    import subprocess
    import sys

    graph = _graph()
    roots = [m for m in graph if m.startswith("cellbrain.vision")]
    seen, todo = set(), list(roots)
    while todo:
        m = todo.pop()
        if m not in seen:
            seen.add(m)
            todo += graph[m]
    assert sorted(m for m in seen if m.startswith(APPLICATIONS)) == []
    code = (
        "import sys, cellbrain.vision.perception, cellbrain.vision.sources, cellbrain.vision.recording; "
        "print(sorted(m for m in sys.modules if m.startswith(('pybullet', 'cellbrain.sim'))))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
