"""The import rules of the layers, read from the source (AST) and from the import graph (grimp).

- No private name crosses a module boundary: no ``from ours import _name`` and no
  ``module._name`` on a module of ours bound by an import, in the packages and in the tests.
- A function-local import says why on its own line: ``# lazy: ...`` (it keeps start-up fast or
  a heavy optional library unloaded) or ``# cycle: ...`` (it breaks an import cycle).
- No import cycle among the modules of ctcr, problems, design and reports (function-local
  imports count: grimp reads every import statement).

The scanners are checked on small sources first, so that a scanner that finds nothing because
it is broken does not pass the rules vacuously.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import grimp
import pytest

from tests.conftest import ROOT

PACKAGES = ("ctcr", "problems", "design", "reports")


REASON = re.compile(r"#\s*(lazy|cycle):\s*\S")


def _module_name(path: Path) -> tuple[str, bool]:
    """(dotted module name, is a package) of a file under ROOT."""
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        return ".".join(parts[:-1]), True
    return ".".join(parts), False


def _sources(*folders: str) -> list[Path]:
    return sorted(p for f in folders for p in (ROOT / f).rglob("*.py"))


def _our_modules() -> set[str]:
    return {_module_name(p)[0] for p in _sources(*PACKAGES)}


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _absolute(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    """The module an ``ImportFrom`` reads from, relative imports resolved."""
    if node.level == 0:
        return node.module or ""
    base = module.split(".") if is_package else module.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def private_uses(source: str, module: str, is_package: bool, ours: set[str]) -> list[str]:
    """The private names of our modules that ``source`` imports or reads off an imported module.

    ``ours`` is the set of our module names; a name bound by ``import a.b [as m]`` or
    ``from a import b`` (``a.b`` a module of ours) is followed through attribute chains
    (``m.c._x`` with ``a.b.c`` a module is found; ``m.SomeClass._x`` is a class's own business).
    """
    tree = ast.parse(source)
    found = []
    modules = {}  # local name -> our module it is bound to
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            src = _absolute(node, module, is_package)
            if src.split(".")[0] not in PACKAGES:
                continue
            for alias in node.names:
                if _private(alias.name):
                    found.append((node.lineno, f"from {src} import {alias.name}"))
                elif f"{src}.{alias.name}" in ours:
                    modules[alias.asname or alias.name] = f"{src}.{alias.name}"
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] not in PACKAGES:
                    continue
                if alias.asname:
                    modules[alias.asname] = alias.name
                else:
                    modules[alias.name.split(".")[0]] = alias.name.split(".")[0]
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and _private(node.attr)):
            continue
        chain, value = [], node.value
        while isinstance(value, ast.Attribute):
            chain.append(value.attr)
            value = value.value
        if not (isinstance(value, ast.Name) and value.id in modules):
            continue
        target = ".".join([modules[value.id], *reversed(chain)])
        if target in ours:
            found.append((node.lineno, f"{target}.{node.attr}"))
    return [f"line {n}: {what}" for n, what in sorted(found)]


def unexplained_local_imports(source: str) -> list[str]:
    """The imports inside a function body without a ``# lazy: ...`` / ``# cycle: ...`` comment
    on one of their own lines."""
    comments = {}
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            comments[tok.start[0]] = tok.string
    found = []

    def visit(node, in_function):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)) and in_function:
                lines = range(child.lineno, (child.end_lineno or child.lineno) + 1)
                if not any(REASON.match(comments.get(i, "")) for i in lines):
                    found.append(f"line {child.lineno}: {ast.unparse(child)}")
            visit(child, in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)))

    visit(ast.parse(source), False)
    return found


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The import cycles of ``graph`` (module -> modules it imports): its strongly connected
    components of more than one module, or of one module importing itself (Tarjan, iterative)."""
    index, low, on_stack, stack, out = {}, {}, set(), [], []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.get(root, ()))))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    component = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        component.append(w)
                        if w == v:
                            break
                    if len(component) > 1 or v in graph.get(v, ()):
                        out.append(sorted(component))
    return sorted(out)


# ------------------------------------------------------------------ the scanners themselves


def test_the_private_name_scanner_finds_both_forms_and_spares_class_attributes():
    ours = {"ctcr", "ctcr.point", "ctcr.sensitivity", "reports", "reports.render"}
    source = (
        "import ctcr.point as point\n"
        "import ctcr\n"
        "from reports import render\n"
        "from ctcr.sensitivity import _stack, check_parameters\n"
        "from .sibling import _helper\n"
        "from numpy import _private_of_numpy\n"
        "from ctcr.point import PointVerdict\n"
        "point._try_map\n"
        "ctcr.point._by_roots\n"
        "render._write_pdf\n"
        "PointVerdict._fields\n"
        "point.__name__\n"
    )
    found = private_uses(source, "ctcr.area_gradient", False, ours)
    assert found == [
        "line 4: from ctcr.sensitivity import _stack",
        "line 5: from ctcr.sibling import _helper",
        "line 8: ctcr.point._try_map",
        "line 9: ctcr.point._by_roots",
        "line 10: reports.render._write_pdf",
    ]


def test_the_local_import_scanner_wants_a_reason_on_the_line():
    source = (
        "import os\n"
        "def f():\n"
        "    import casadi  # lazy: a native library\n"
        "    import json\n"
        "    from a import (  # cycle: a imports this module\n"
        "        b,\n"
        "    )\n"
        "    import shapely  # needed\n"
        "    def g():\n"
        "        import numpy  # lazy:\n"
        "class C:\n"
        "    import re\n"
        "    def m(self):\n"
        "        from x import y\n"
    )
    assert unexplained_local_imports(source) == [
        "line 4: import json",
        "line 8: import shapely",
        "line 10: import numpy",
        "line 14: from x import y",
    ]


def test_the_cycle_finder_reports_each_cycle_once():
    graph = {
        "a": {"b"},
        "b": {"c"},
        "c": {"a", "d"},
        "d": {"e"},
        "e": set(),
        "f": {"f"},
        "g": {"h"},
        "h": {"g", "e"},
    }
    assert cycles(graph) == [["a", "b", "c"], ["f"], ["g", "h"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


# ------------------------------------------------------------------------------- the rules


@pytest.mark.parametrize("folder", [*PACKAGES, "tests"])
def test_no_private_name_crosses_a_module_boundary(folder):
    ours = _our_modules()
    found = []
    for path in _sources(folder):
        module, is_package = _module_name(path)
        uses = private_uses(path.read_text(encoding="utf-8"), module, is_package, ours)
        found += [f"{path.relative_to(ROOT)} {u}" for u in uses]
    assert not found, "private names used across modules:\n" + "\n".join(found)


@pytest.mark.parametrize("package", PACKAGES)
def test_every_function_local_import_says_why(package):
    found = []
    for path in _sources(package):
        rel = path.relative_to(ROOT).as_posix()
        found += [f"{rel} {u}" for u in unexplained_local_imports(path.read_text("utf-8"))]
    assert not found, (
        "function-local imports without '# lazy: why' or '# cycle: why' on their line:\n"
        + "\n".join(found)
    )


def test_no_import_cycle_among_our_modules():
    graph = grimp.build_graph(*PACKAGES, cache_dir=None)
    assert _our_modules() <= set(graph.modules)  # the graph read this tree, all of it
    edges = {m: set(graph.find_modules_directly_imported_by(m)) for m in graph.modules}
    found = cycles(edges)
    assert not found, "import cycles:\n" + "\n".join(" -> ".join(c) for c in found)
