"""The Python API for notebooks: problems from arrays, plain-data results, figures into Axes."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from ctcr import DelaySystem, rightmost_roots, stability_map
from ctcr.errors import InputError
from problems.load import Problem
from tests.conftest import ROOT

A = [[0.0, 1.0], [1000.0, 0.0]]
B = [[0.0], [20.0]]
K = [[112.5, 2.5]]


def test_problem_from_arrays_and_from_a_statespace_given_positionally():
    control = pytest.importorskip("control")
    p = Problem.from_arrays(
        A,
        B,
        K,
        lines=[[0], [1]],
        kind="measurement",
        box=[[0.0, 0.03], [0.0, 0.03]],
        inherent=[0.001, 0.001],
        sample_period=5e-4,
        names=["tau_pos", "tau_speed"],
    )
    q = Problem.from_arrays(
        control.ss(A, B, np.eye(2), 0), K, lines=[[0], [1]], box=[[0.0, 0.03], [0.0, 0.03]]
    )
    np.testing.assert_array_equal(p.system.A0, q.system.A0)
    for a, b in zip(p.system.A, q.system.A):
        np.testing.assert_array_equal(a, b)
    s = DelaySystem.from_feedback(control.ss(A, B, np.eye(2), 0), K, [[0], [1]])
    np.testing.assert_array_equal(s.A[1], p.system.A[1])
    assert len(repr(p)) < 200 and "2 states" in repr(p)
    json.dumps(p.to_dict(), allow_nan=False)


@pytest.mark.parametrize(
    "kw, field",
    [
        ({"lines": [[0], [5]]}, "delays.lines[1]"),
        ({"lines": 5}, "delays.lines"),
        ({"lines": None}, "delays.lines"),
        ({"lines": "ab"}, "delays.lines"),
        ({"box": [[0.0, 1.0]]}, "analysis.box"),
        ({"kind": "sideways"}, "delays.kind"),
        ({"inherent": [0.1]}, "delays.inherent"),
    ],
)
def test_problem_from_arrays_names_the_bad_field(kw, field):
    args = {"lines": [[0], [1]], "box": [[0.0, 0.03], [0.0, 0.03]], **kw}
    with pytest.raises(InputError) as exc:
        Problem.from_arrays(A, B, K, **args)
    assert exc.value.field == field


def test_results_have_to_dict_and_short_reprs():
    p = Problem.from_arrays(A, B, K, lines=[[0], [1]], box=[[0.0, 0.03], [0.0, 0.03]])
    m = stability_map(p.system, p.box_list)
    json.dumps(m.to_dict(), allow_nan=False)
    assert len(repr(m)) < 250 and "pocket" in repr(m)
    one = stability_map(
        DelaySystem.from_feedback([[0, 1], [0, -10]], [[0], [100]], [[2, 0.1]], [[0, 1]]),
        [[0.0, 0.4]],
    )
    assert json.loads(json.dumps(one.to_dict()))["stable_length"] == pytest.approx(
        one.stable_length
    )
    assert len(repr(one)) < 200
    r = rightmost_roots(p.system, [0.001, 0.002], count=2)
    assert len(repr(r)) < 200 and "certified" in repr(r)
    json.dumps(r.to_dict())
    from design.scheduling.schedule import schedule_delays

    s = schedule_delays(m, p.system, [0.001, 0.001], 5e-4, 1)
    json.dumps(s.to_dict(), allow_nan=False)
    assert len(repr(s)) < 250
    from ctcr.dominant import dominant_map

    dm = dominant_map(p.system, np.linspace(0, 0.03, 5), np.linspace(0, 0.03, 5), stability=m)
    json.dumps(dm.to_dict(), allow_nan=False)
    assert len(repr(dm)) < 200


def test_figures_draw_into_a_given_axes_and_return_it():
    from matplotlib.figure import Figure

    from reports.figures import (
        dominant_line_figure,
        schedule_figure,
        stability_map_figure,
    )

    p = Problem.from_arrays(
        A, B, K, lines=[[0], [1]], box=[[0.0, 0.03], [0.0, 0.03]], names=["tau_pos", "tau_speed"]
    )
    m = stability_map(p.system, p.box_list)
    fig = Figure()
    ax1, ax2, ax3 = fig.subplots(1, 3)
    assert (
        stability_map_figure(m, ax=ax1, points={"a": (0.005, 0.01), "b": (0.0052, 0.0101)}) is ax1
    )
    assert ax1.get_xlabel() == r"$\tau_{pos}$ (s)" and ax1.get_ylabel() == r"$\tau_{speed}$ (s)"
    texts = [t for t in ax1.texts] + [
        c for c in ax1.get_children() if type(c).__name__ == "Annotation"
    ]
    fig.canvas.draw()
    boxes = [
        t.get_window_extent()
        for t in ax1.get_children()
        if type(t).__name__ == "Annotation" and t.get_text() in ("a", "b")
    ]
    assert len(boxes) == 2 and not boxes[0].overlaps(boxes[1]), "point labels overlap"
    assert texts
    assert (
        schedule_figure(
            m,
            [
                {
                    "inherent": [0.001, 0.001],
                    "scheduled": [0.003, 0.009],
                    "label": "s",
                    "margin": 0.001,
                }
            ],
            ax=ax2,
        )
        is ax2
    )
    assert dominant_line_figure([0, 1, 2], [-1.0, -0.5, 0.2], ax=ax3) is ax3


def test_unstable_regions_labelled_and_tiny_pockets_zoomed(case_i, map_case_i):
    from matplotlib.figure import Figure

    from reports.figures import stability_map_figure

    fig = Figure()
    ax = fig.subplots()
    stability_map_figure(map_case_i, ax=ax, points=case_i.points)
    counts = {t.get_text() for t in ax.texts}
    assert counts & {str(r.unstable_roots) for r in map_case_i.regions if r.unstable_roots}
    assert ax.child_axes, "the small pocket of case I has no zoomed inset"


def test_importing_the_figure_modules_does_not_change_the_backend():
    code = (
        "import matplotlib; matplotlib.use('svg'); "
        "import reports.figures, reports.sim_figures, reports.whatif_figure; "
        "print(matplotlib.get_backend())"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out == "svg"
