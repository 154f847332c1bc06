"""The layout: packages in layers, no import circle, the pipeline in short stages, the map.

Layers, lowest first (a module imports only its own layer or lower ones, and no circle
within a layer); ``planner`` never imports the HTTP layer. Every import counts, the lazy
ones inside functions too: an import circle through a function body still ties the two
modules together (issue 25 found two of them that way).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = (
    "planner.errors",
    "planner.cache",
    "planner.robot",
    "planner.problem",
    "planner.chain",
    "planner.checks",
    "planner.optimisation",
    "planner.answer",
    "planner.memory",
    "planner.pipeline",
    "planner.api",
    "planner.sweep",
    "planner",
    "app",
)
HTTP = ("fastapi", "starlette", "uvicorn", "app")
MAX_PIPELINE_FUNCTION = 80  # lines, docstring included


def modules() -> dict[str, Path]:
    """Every module of planner/ and app/ by dotted name (a package by its own name)."""
    out = {}
    for pkg in ("planner", "app"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts.pop()
            out[".".join(parts)] = path
    return out


def imports(path: Path, known: set[str]) -> set[str]:
    """The project modules a module imports (``from a.b import c`` is a.b.c where that is
    a module, else a.b)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for a in node.names:
                sub = f"{node.module}.{a.name}"
                out.add(sub if sub in known else node.module)
    return out


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {m: {i for i in imports(p, known) if i in known and i != m} for m, p in mods.items()}


def layer(module: str) -> int:
    best = max((p for p in LAYERS if module == p or module.startswith(p + ".")), key=len)
    return LAYERS.index(best)


def cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in g[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def test_no_import_circle() -> None:
    assert cycles(graph()) == []


def test_the_circle_finder_finds_a_circle() -> None:
    g = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(g) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_every_import_goes_down_the_layers() -> None:
    upward = [
        f"{m} ({LAYERS[layer(m)]}) imports {i} ({LAYERS[layer(i)]})"
        for m, deps in graph().items()
        for i in sorted(deps)
        if layer(i) > layer(m)
    ]
    assert upward == []


def test_a_module_of_every_layer_exists() -> None:
    assert {LAYERS[layer(m)] for m in modules()} == set(LAYERS)


def test_the_planner_never_imports_the_http_layer() -> None:
    bad = []
    for m, path in modules().items():
        if not m.startswith("planner"):
            continue
        for i in imports(path, set()):
            if i.split(".")[0] in HTTP:
                bad.append(f"{m} imports {i}")
    assert bad == []


def test_old_import_paths_keep_working() -> None:
    import planner.pipeline
    import planner.robot
    from planner.answer.plan import Plan
    from planner.robot.model import RobotModel

    assert planner.answer.plan.Plan is Plan
    assert planner.robot.RobotModel is RobotModel
    assert callable(planner.pipeline.run) and callable(planner.pipeline.feasibility_report)


def test_pipeline_functions_are_short() -> None:
    long = []
    for path in sorted((ROOT / "planner" / "pipeline").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1  # type: ignore[operator]
                if n > MAX_PIPELINE_FUNCTION:
                    long.append(f"{path.name}:{node.name} {n} lines")
    assert long == []


def test_every_module_has_a_docstring_naming_what_it_does() -> None:
    missing = [m for m, p in modules().items() if not ast.get_docstring(ast.parse(p.read_text()))]
    assert missing == []


ARCH = ROOT / "docs" / "architecture.md"


def listed() -> set[str]:
    """The module paths docs/architecture.md's package map lists (`planner/x/y.py`)."""
    return set(re.findall(r"^\| `((?:planner|app)/[\w/]+\.py)` \|", ARCH.read_text(), re.M))


def test_the_architecture_page_lists_every_module() -> None:
    files = {str(p.relative_to(ROOT)) for p in modules().values()}
    assert sorted(files - listed()) == [], "modules missing from docs/architecture.md"
    assert sorted(listed() - files) == [], "docs/architecture.md lists modules that do not exist"


@pytest.mark.parametrize("name", ["README.md"])
def test_the_readme_links_the_architecture_page(name: str) -> None:
    assert "docs/architecture.md" in (ROOT / name).read_text()
