"""The packages' import graph, read from the source files' syntax trees.

Dependencies point one way (docs/development.md, "Conventions"): the plant and the controllers
do not know each other, figures sit above both and below the experiments, the CLI on top,
and neither package imports in a circle. Function-local and ``TYPE_CHECKING`` imports count:
a circle hidden inside a function is still a circle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = {
    "softservo": ROOT / "python" / "softservo",
    "camera_tracking": ROOT / "tools" / "camera_tracking",
}
#: Compiled submodules (no .py source): importing them does not run a package's __init__.
EXTENSIONS = {"softservo._fem"}

#: Rank of each part of softservo: a module may import only parts of lower or equal rank,
#: and parts of equal rank only when they are the same part.
LAYERS = {
    "softservo": 0,  # the model: scenes, Robot, the robot interface (top-level modules)
    "softservo.control": 1,
    "softservo.plant": 1,
    "softservo.plots": 2,
    "softservo.experiments": 3,
    "softservo.cli": 4,
}


def _module_name(package: str, root: Path, path: Path) -> str:
    parts = [package, *path.relative_to(root).with_suffix("").parts]
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    out = {}
    for package, root in PACKAGES.items():
        for path in sorted(root.rglob("*.py")):
            out[_module_name(package, root, path)] = path
    return out


def _imports(name: str, path: Path, known: set[str]) -> set[str]:
    """Modules of ``known`` that ``name`` imports (anywhere in the file)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                source = ".".join(base + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            submodules = [f"{source}.{a.name}" for a in node.names]
            subs = [m for m in submodules if m in known or m in EXTENSIONS]
            out.update(subs)
            if len(subs) < len(submodules):  # a name defined in ``source`` itself
                out.add(source)
    return {m for m in out if m in known and m != name}


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    modules = _modules()
    known = set(modules)
    return {name: _imports(name, path, known) for name, path in modules.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph.get(v, ()):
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
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _part(module: str) -> str:
    """The layer a module belongs to: its softservo subpackage, or the model."""
    for part in sorted(LAYERS, key=len, reverse=True):
        if module == part or module.startswith(part + "."):
            return part
    return module


def test_the_graph_sees_the_packages(graph):
    # The reader must find real edges, or every test below passes vacuously.
    assert "softservo.control.controllers" in graph["softservo.control.loop"]
    assert "camera_tracking.triangulation" in graph["camera_tracking.matching"]
    assert len(graph) > 80


def test_no_import_circles(graph):
    assert _cycles(graph) == []


def test_no_circles_between_subpackages(graph):
    parts: dict[str, set[str]] = {}
    for name, deps in graph.items():
        if name.startswith("softservo"):
            src = _part(name)
            parts.setdefault(src, set()).update(
                _part(d) for d in deps if d.startswith("softservo") and _part(d) != src
            )
    assert _cycles(parts) == []


def test_plant_does_not_import_control(graph):
    bad = {
        name: sorted(d for d in deps if _part(d) == "softservo.control")
        for name, deps in graph.items()
        if name.startswith("softservo.plant")
    }
    assert {k: v for k, v in bad.items() if v} == {}


def test_dependencies_point_one_way(graph):
    upward = []
    for name, deps in graph.items():
        if not name.startswith("softservo"):
            continue
        src = _part(name)
        for dep in deps:
            if not dep.startswith("softservo"):
                continue
            dst = _part(dep)
            if dst != src and LAYERS[dst] >= LAYERS[src]:
                upward.append(f"{name} -> {dep}")
    assert upward == []


def test_the_tracker_stands_apart(graph):
    assert [
        n
        for n, d in graph.items()
        if n.startswith("camera_tracking") and any(x.startswith("softservo") for x in d)
    ] == []


def test_cycle_finder_finds_cycles():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_contracts_are_cited_from_our_docs():
    # The original design notes live outside the repository; what code relies on is in
    # docs/contracts.md (and the pages it names), so nothing may cite the notes instead.
    outside = ("DESIGN" + ".md", "STYLE" + ".md")
    citing = [
        str(path.relative_to(ROOT))
        for folder in ("python", "tools", "tests", "docs", "scripts", "benchmarks")
        for path in sorted((ROOT / folder).rglob("*"))
        if path.suffix in {".py", ".md", ".toml"}
        and any(name in path.read_text(encoding="utf-8") for name in outside)
    ]
    assert citing == []
    assert (ROOT / "docs" / "contracts.md").is_file()
