"""Every process the project starts is started in design/execution.

An AST scan of the shipped packages (ctcr, problems, design, reports) for what starts processes:
the ``multiprocessing``, ``subprocess`` and Dask ``distributed`` modules, a
``ProcessPoolExecutor``, and the ``os`` calls that fork or run programs. Only modules of
``design/execution`` may use them; the scan is checked to see the uses that are there.
"""

from __future__ import annotations

import ast

from tests.conftest import ROOT

PACKAGES = ("ctcr", "problems", "design", "reports")
ALLOWED = ROOT / "design" / "execution"
#: Modules whose import starts, or exists to start, other processes.
MODULES = ("multiprocessing", "subprocess", "distributed", "dask.distributed", "loky", "joblib")
#: Names imported from a module that start processes.
NAMES = {("concurrent.futures", "ProcessPoolExecutor")}
#: os functions that fork or run another program.
OS_CALLS = {
    "fork",
    "forkpty",
    "system",
    "popen",
    "posix_spawn",
    "posix_spawnp",
    *(f"exec{s}" for s in ("l", "le", "lp", "lpe", "v", "ve", "vp", "vpe")),
    *(f"spawn{s}" for s in ("l", "le", "lp", "lpe", "v", "ve", "vp", "vpe")),
}


def _is(mod: str, names) -> bool:
    return any(mod == m or mod.startswith(m + ".") for m in names)


def process_uses(source: str) -> list:
    """(line, what) of every use in ``source`` of something that starts a process."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names if _is(a.name, MODULES)]
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            if _is(node.module, MODULES):
                out.append((node.lineno, node.module))
            out += [
                (node.lineno, f"{node.module}.{a.name}")
                for a in node.names
                if (node.module, a.name) in NAMES or (node.module == "os" and a.name in OS_CALLS)
            ]
        elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name):
            if node.value.id == "os" and node.attr in OS_CALLS:
                out.append((node.lineno, f"os.{node.attr}"))
            elif node.attr == "ProcessPoolExecutor":
                out.append((node.lineno, f"{node.value.id}.ProcessPoolExecutor"))
    return sorted(out)


def _modules():
    for pkg in PACKAGES:
        yield from sorted((ROOT / pkg).rglob("*.py"))


def test_only_design_execution_starts_processes():
    outside = [
        f"{p.relative_to(ROOT)}:{line}: {what}"
        for p in _modules()
        if ALLOWED not in p.parents
        for line, what in process_uses(p.read_text(encoding="utf-8"))
    ]
    assert not outside, "processes started outside design/execution:\n" + "\n".join(outside)


def test_the_scan_sees_the_uses_in_design_execution():
    """Not vacuous: the executor's pool, the background process and the Dask client are found."""
    found = {
        p.name: {w for _, w in process_uses(p.read_text(encoding="utf-8"))}
        for p in sorted(ALLOWED.glob("*.py"))
    }
    assert "concurrent.futures.ProcessPoolExecutor" in found["pool.py"]
    assert "dask.distributed" in found["pool.py"]
    assert {"multiprocessing", "concurrent.futures.ProcessPoolExecutor"} <= found["background.py"]


def test_the_scan_catches_each_kind_of_use():
    src = (
        "import multiprocessing as mp\n"
        "import subprocess\n"
        "from concurrent.futures import ProcessPoolExecutor, ThreadPoolExecutor\n"
        "import concurrent.futures as cf\n"
        "from os import fork\n"
        "import os\n"
        "pool = cf.ProcessPoolExecutor(2)\n"
        "os.system('true')\n"
        "os.getpid()\n"
        "from dask.distributed import Client\n"
    )
    assert [w for _, w in process_uses(src)] == [
        "multiprocessing",
        "subprocess",
        "concurrent.futures.ProcessPoolExecutor",
        "os.fork",
        "cf.ProcessPoolExecutor",
        "os.system",
        "dask.distributed",
    ]
