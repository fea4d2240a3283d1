"""The report as a web page: its one script, the hash that lets it run, and the maps' grid data.

The HTML report carries one hand-written script (``templates/report.js``: sortable tables and
hover read-outs on the maps' grids), inline, with no library and no request. The page's
Content-Security-Policy allows exactly that script by its SHA-256 (:func:`script_source`), and
the page's style sheet likewise (:func:`csp_source`), so any other script or style, inline or
fetched, is refused by the browser. The maps' grid data is embedded
as JSON data blocks (``<script type="application/json">``, which a browser never runs), written
by :func:`json_block` with every ``<`` escaped so that no text in the data can close the block.

A case's grid is ``result["cases"][key]["dominant"]["grid"]``, the grid the dominant-root figure
was drawn from (``real[i][j]`` at ``(tau1[i], tau2[j])``; ``boundary`` is optional)::

    two delays: {"tau1": [s], "tau2": [s], "real": [[1/s or null]],
                 "unstable_roots": [[int or null]], "boundary": [[bool]]}
    one delay:  {"tau": [s], "real": [1/s or null], "unstable_roots": [int or null]}

``unstable_roots`` is the exact CTCR count at the grid point, ``boundary`` marks points on a
stability boundary. The print style hides the read-outs and the navigation bar, so the PDF is
the same document without them.
"""

from __future__ import annotations

import base64
import hashlib
import json
import math
from pathlib import Path

from markupsafe import Markup

from .checks import fail

__all__ = ["csp_source", "explorers", "json_block", "script_source"]

SCRIPT = Path(__file__).resolve().parent / "templates" / "report.js"


def csp_source(text: str) -> Markup:
    """The Content-Security-Policy source ``'sha256-...'`` that allows an inline ``<script>``
    or ``<style>`` element holding exactly ``text``."""
    digest = base64.b64encode(hashlib.sha256(text.encode("utf-8")).digest()).decode("ascii")
    return Markup(f"'sha256-{digest}'")


def script_source() -> tuple[Markup, Markup]:
    """(the script's text, its CSP source): the hash of exactly the text the page holds
    between ``<script>`` and ``</script>``."""
    text = SCRIPT.read_text(encoding="utf-8")
    if "</" in text:
        raise ValueError(f"{SCRIPT.name} must not contain '</' (it is inlined in the page)")
    return Markup(text), csp_source(text)


def json_block(data) -> Markup:
    """``data`` as JSON for a ``<script type="application/json">`` block: ``<``, ``>`` and
    ``&`` written as ``\\u003c`` etc., so that no string in it can end the block."""
    text = json.dumps(data, allow_nan=False, separators=(",", ":"))
    return Markup(text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026"))


def _numbers(xs, where: str, kind: str) -> list:
    """A list of finite numbers (``kind`` "tau": increasing delays), or a ReportError."""
    if not isinstance(xs, list) or len(xs) < 1:
        fail(where, "must be a non-empty list of delays (s)")
    for k, x in enumerate(xs):
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            fail(f"{where}[{k}]", f"must be a finite number, got {x!r}")
    if kind == "tau" and any(b <= a for a, b in zip(xs, xs[1:])):
        fail(where, "must be increasing")
    return [float(x) for x in xs]


def _cells(rows, shape, where: str, ok, what: str) -> list:
    """A list of lists of ``shape`` whose entries pass ``ok``, or a ReportError."""
    n1, n2 = shape
    if not isinstance(rows, list) or len(rows) != n1:
        fail(where, f"must be {n1} rows (one per value of the first delay)")
    for i, row in enumerate(rows):
        if not isinstance(row, list) or len(row) != n2:
            fail(f"{where}[{i}]", f"must be {n2} values (one per value of the second delay)")
        for j, x in enumerate(row):
            if not ok(x):
                fail(f"{where}[{i}][{j}]", f"must be {what}, got {x!r}")
    return rows


def _real(x) -> bool:
    return x is None or (not isinstance(x, bool) and isinstance(x, (int, float)))


def _count(x) -> bool:
    return x is None or (isinstance(x, int) and not isinstance(x, bool) and x >= 0)


def grid_payload(grid, where: str, names, title: str, units=None) -> dict:
    """The checked grid of one case as the script reads it: ``{"delays", "names", "tau1",
    "tau2", "real", "unstable", "boundary", "title", "time", "rate"}`` with one row per tau1
    value (one delay: ``tau2`` empty, one value per row); ``time`` and ``rate`` are the labels
    of the problem's time unit and its inverse (``units``: the view's ``u``; seconds without)."""
    if not isinstance(grid, dict):
        fail(where, f"must be a dict, got {type(grid).__name__}")
    if "tau" in grid:
        tau1 = _numbers(grid["tau"], f"{where}.tau", "tau")
        tau2: list = []
        n2 = 1

        def column(key):
            xs = grid.get(key)
            if not isinstance(xs, list) or len(xs) != len(tau1):
                fail(f"{where}.{key}", f"must be {len(tau1)} values, one per delay")
            return [[x] for x in xs]

        real, unstable = column("real"), column("unstable_roots")
        boundary = [[False]] * len(tau1)
        delays = 1
    else:
        tau1 = _numbers(grid.get("tau1"), f"{where}.tau1", "tau")
        tau2 = _numbers(grid.get("tau2"), f"{where}.tau2", "tau")
        n2 = len(tau2)
        real, unstable = grid.get("real"), grid.get("unstable_roots")
        boundary = grid.get("boundary") or [[False] * n2 for _ in tau1]
        delays = 2
    shape = (len(tau1), n2)
    _cells(real, shape, f"{where}.real", _real, "a number or null")
    _cells(unstable, shape, f"{where}.unstable_roots", _count, "a count (int >= 0) or null")
    _cells(boundary, shape, f"{where}.boundary", lambda x: isinstance(x, bool), "true or false")
    return {
        "delays": delays,
        "names": list(names)[:delays],
        "title": title,
        "tau1": tau1,
        "tau2": tau2,
        "real": real,
        "unstable": unstable,
        "boundary": boundary,
        "time": (units or {}).get("time", "s"),
        "rate": (units or {}).get("rate", "1/s"),
    }


def explorers(inp, delay_names, units=None) -> dict:
    """``{case key: payload}`` of every case whose dominant-root data holds a grid
    (``units``: the unit labels the read-out prints, :func:`grid_payload`)."""
    out = {}
    for key, case in (inp.cases or {}).items():
        grid = (case.dominant or {}).get("grid")
        if grid is None:
            continue
        m = 1 if isinstance(grid, dict) and "tau" in grid else 2
        names = list(delay_names or [])
        if len(names) < m:
            names = ["tau"] if m == 1 else ["tau1", "tau2"]
        where = f"result.cases.{key}.dominant.grid"
        out[key] = grid_payload(grid, where, names, case.title, units)
    return out
