"""The README's Python example runs as written (with a small plant of its own)."""

from __future__ import annotations

import json

import numpy as np

from tests.conftest import ROOT


def _python_example() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("## Python", 1)[1].split("\n## ", 1)[0]
    lines, started = [], False
    for line in section.splitlines():
        if line.startswith("    "):
            lines.append(line[4:])
            started = True
        elif started and line.strip():
            break
        elif started:
            lines.append("")
    return "\n".join(lines)


def test_readme_python_example_runs():
    code = _python_example()
    assert "Problem.from_arrays" in code and "stability_map" in code
    env = {
        "A": np.array([[0.0, 1.0], [-2.0, -0.3]]),
        "B": np.eye(2),
        "K": np.array([[1.0, 0.2], [0.1, 0.8]]),
    }
    exec(compile(code, "README.md", "exec"), env)  # noqa: S102 - the README's own code
    m, r, s, d = env["m"], env["r"], env["s"], env["d"]
    assert r.certified and s.feasible and env["ok"]
    assert env["inside"] and env["fig"] is not None
    # the design's best gain is re-checked by an independent route: its own exact map
    from ctcr import stability_map

    best = env["prob"].with_gain(np.asarray(d.best.K), 1.0)
    mb = stability_map(best.system, best.box_list)
    assert mb.query(d.best.schedule["tau"]).verdict == "stable"
    json.dumps(d.to_dict(), allow_nan=False)
    json.dumps(m.to_dict(), allow_nan=False)
    json.dumps(r.to_dict(), allow_nan=False)
    # the scheduled point is inside a pocket of the exact map, as the schedule says
    assert m.query(s.tau).verdict == "stable"
