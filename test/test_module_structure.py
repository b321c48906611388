"""The import structure of src/: no import cycle between modules, and no import inside a function of
the packages that must show their dependencies at the top (analysis, reproduction, bringup).

Read from the source with ast (nothing is imported): a module's imports are the ``import`` statements
of its body (also under a module-level ``if``/``try``), resolved to the workspace's modules (``from
pkg import name`` is an edge to ``pkg.name`` when that is a module, else to ``pkg``)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parent.parent / "src"
TOP_LEVEL_ONLY = ("pi2_analysis", "pi2_reproduction", "pi2_bringup")


def modules(src: Path = SRC) -> dict[str, Path]:
    """Every module of src/<package>/<package>/ by dotted name (a package is its __init__)."""
    out = {}
    for path in src.glob("*/*/**/*.py"):
        rel = path.relative_to(src).parts[1:]  # drop the ament package directory
        if rel[0] != path.relative_to(src).parts[0] or "build" in rel:
            continue
        parts = list(rel[:-1]) + ([] if rel[-1] == "__init__.py" else [rel[-1][:-3]])
        out[".".join(parts)] = path
    return out


def _module_level(body):
    for node in body:
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        elif isinstance(node, (ast.If, ast.Try)):
            inner = list(node.body) + list(getattr(node, "orelse", []))
            inner += [s for h in getattr(node, "handlers", []) for s in h.body] + list(getattr(node, "finalbody", []))
            yield from _module_level(inner)


def imports_of(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in _module_level(tree.body):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            base = node.module or ""
            if node.level:
                anchor = package.split(".")
                anchor = anchor[: len(anchor) - (node.level - 1)]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        for t in targets:
            while t and t not in known:  # import a.b.c of a module a.b: the edge goes to a.b
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


def test_the_module_map_is_read():
    found = modules()
    assert {"pi2_learner.learner", "pi2_analysis.plots", "pi2_reproduction.sweep", "pi2_bringup.graph"} <= set(found)
    assert "pi2_reproduction.sweep" in imports_of("pi2_reproduction.report", found["pi2_reproduction.report"], found)


def find_cycle(src: Path = SRC) -> list[str]:
    """One import cycle (its modules, the first repeated at the end), or [] if there is none."""
    known = modules(src)
    graph = {name: imports_of(name, path, known) for name, path in known.items()}
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    stack: list[str] = []

    def visit(m: str) -> list[str]:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return stack[stack.index(n) :] + [n]
            if n not in state and (cycle := visit(n)):
                return cycle
        stack.pop()
        state[m] = 2
        return []

    for m in sorted(graph):
        if m not in state and (cycle := visit(m)):
            return cycle
    return []


def test_a_cycle_is_found(tmp_path):
    pkg = tmp_path / "demo" / "demo"
    pkg.mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "report.py").write_text("from . import sweep as sw\n")
    (pkg / "sweep.py").write_text("import json\ntry:\n    from demo.report import x\nexcept ImportError:\n    pass\n")
    assert find_cycle(tmp_path) == ["demo.report", "demo.sweep", "demo.report"]
    (pkg / "sweep.py").write_text("def f():\n    from .report import x\n")  # a function's: not an edge
    assert find_cycle(tmp_path) == []


def test_no_import_cycle_between_modules():
    cycle = find_cycle()
    assert not cycle, "import cycle: " + " -> ".join(cycle)


@pytest.mark.parametrize("package", TOP_LEVEL_ONLY)
def test_no_import_inside_a_function(package):
    """An import inside a function hides a dependency (and, here, hid the report <-> sweep cycle)."""
    found = []
    for name, path in modules().items():
        if name.split(".")[0] != package:
            continue
        for fn in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                found += [
                    f"{path.relative_to(SRC)}:{n.lineno} in {fn.name}()"
                    for n in ast.walk(fn)
                    if isinstance(n, (ast.Import, ast.ImportFrom))
                ]
    assert not found, "imports inside functions:\n" + "\n".join(found)
