"""Notebook-grade results: a short ``repr``, an escaped ``_repr_html_`` holding the numbers, and
``.plot(ax)`` drawing into the Axes it is given (its legend inside that Axes, no figure legend).

Small cases only: a two-state plant with two delays whose map and 7 x 6 dominant grid take
about 0.3 s, and the DC servo of problems/dc_servo.toml (one delay) built from a python-control
``StateSpace``, designed with the given gain (one candidate). Every drawing is checked against
the result it draws (the same numbers), not only for being there.
"""

from __future__ import annotations

import html
import re

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ctcr import DelaySystem, dominant_map, rightmost_roots, stability_map
from ctcr.display import html_table
from ctcr.single import single_delay_map

MARKUP = "<b>x</b>"


def _axes() -> Axes:
    fig = Figure(figsize=(5, 4))
    FigureCanvasAgg(fig)
    return fig.subplots()


def _legend_inside(ax: Axes) -> None:
    """The Axes has a legend, drawn inside its own box; the figure has none."""
    fig = ax.figure
    assert fig.legends == [], "a figure-level legend was added to the user's figure"
    leg = ax.get_legend()
    assert leg is not None
    fig.canvas.draw()
    box, outer = leg.get_window_extent(), ax.get_window_extent()
    # one pixel of slack: the frame's line width is drawn across the boundary
    assert box.x0 >= outer.x0 - 1 and box.x1 <= outer.x1 + 1, (box, outer)
    assert box.y0 >= outer.y0 - 1 and box.y1 <= outer.y1 + 1, (box, outer)


def _short(r: str, start: str) -> None:
    assert r.startswith(start) and "\n" not in r and len(r) < 220, r


def _text(h: str) -> str:
    """The text a browser shows of an HTML fragment (tags dropped, entities read, runs of
    white space one space)."""
    return " ".join(html.unescape(re.sub(r"<[^>]+>", " ", h)).split())


@pytest.fixture(scope="module")
def plane():
    """A two-delay system (one delay named with markup), its map and a 7 x 6 dominant grid."""
    s = DelaySystem(
        np.array([[0.0, 1.0], [-1.0, -0.5]]),
        [np.array([[0.0, 0.0], [-0.6, 0.0]]), np.array([[0.0, 0.0], [0.0, -0.8]])],
        names=(MARKUP, "tau2"),
    )
    m = stability_map(s, [[0.0, 4.0], [0.0, 4.0]])
    dm = dominant_map(s, np.linspace(0.0, 4.0, 7), np.linspace(0.0, 4.0, 6), stability=m)
    return s, m, dm


def test_html_table_escapes_every_string():
    h = html_table(MARKUP, [(MARKUP, MARKUP), ("n", 0.123456789), (None, "left out")])
    assert "<b>" not in h and h.count("&lt;b&gt;x&lt;/b&gt;") == 3
    assert "0.1235" in h and "left out" not in h


def test_two_delay_map(plane):
    s, m, _ = plane
    _short(repr(m), "StabilityMap(")
    h = m._repr_html_()
    assert "<b>" not in h and "&lt;b&gt;" in h  # the delay's name is text
    t = _text(h)
    assert f"{m.stable_area:.4g}" in t and f"stable pockets {len(m.pockets)}" in t
    for p in m.pockets:
        assert f"{p.area:.4g}" in t
    ax = _axes()
    assert m.plot(ax, points={"P": (1.0, 1.0)}) is ax
    _legend_inside(ax)
    # every pocket is one patch, drawn through the pocket's own vertices
    assert len(ax.patches) == len(m.pockets)
    for patch, p in zip(ax.patches, m.pockets):
        assert np.allclose(patch.get_path().vertices[: len(p.polygon)], p.polygon)
    assert ax.get_xlim() == (m.lo[0], m.hi[0]) and ax.get_ylim() == (m.lo[1], m.hi[1])


def test_single_delay_map():
    m = single_delay_map(np.array([[0.0, 1.0], [0.0, -10.0]]), np.array([[0, 0], [-200, -10.0]]),
                         0.0, 0.4)  # fmt: skip
    _short(repr(m), "SingleDelayMap(")
    t = _text(m._repr_html_())
    assert f"{m.stable_length:.4g}" in t
    for a, b in m.stable_intervals:
        assert f"[{a:.4g}, {b:.4g}]" in t
    ax = _axes()
    assert m.plot(ax) is ax
    _legend_inside(ax)
    # one vertical line per crossing, at the crossing delay
    xs = sorted(ln.get_xdata()[0] for ln in ax.lines if len(ln.get_xdata()) == 2)
    assert np.allclose(xs, sorted(c.tau for c in m.crossings))


def test_dominant_map(plane):
    _, _, dm = plane
    _short(repr(dm), "DominantMap(")
    t = _text(dm._repr_html_())
    i, j = np.unravel_index(np.nanargmin(dm.real), dm.real.shape)
    assert f"{dm.real[i, j]:.4g}" in t and f"[{dm.tau1[i]:.4g}, {dm.tau2[j]:.4g}]" in t
    ax = _axes()
    assert dm.plot(ax) is ax
    _legend_inside(ax)
    # the colour bar is an inset of this Axes (inside it), the mesh holds the grid's values
    assert ax.figure.axes[0] is ax and len(ax.child_axes) == 1
    mesh = ax.collections[0]
    assert np.allclose(np.asarray(mesh.get_array()).reshape(dm.tau2.size, dm.tau1.size),
                       dm.real.T)  # fmt: skip


def test_roots(plane):
    s, _, _ = plane
    r = rightmost_roots(s, [1.0, 2.0], count=4)
    _short(repr(r), "RootsResult(")
    t = _text(r._repr_html_())
    d = r.dominant
    assert f"{d.real:.4g}" in t and str(r.status) in t
    assert f"unstable roots {r.unstable_count()}" in t
    ax = _axes()
    assert r.plot(ax) is ax
    _legend_inside(ax)
    pts = next(ln for ln in ax.lines if ln.get_marker() == "x")
    assert np.allclose(pts.get_xdata() + 1j * pts.get_ydata(), r.roots)
    # no Axes given: a new Figure holding one Axes, returned
    fig = r.plot()
    assert isinstance(fig, Figure) and len(fig.axes) == 1


# ------------------------------------------------------------------------ design's results


@pytest.fixture(scope="module")
def servo():
    """The DC servo of problems/dc_servo.toml from a StateSpace (title with markup): its map,
    schedule, a design with the given gain, a two-value what-if and a short twin run."""
    control = pytest.importorskip("control")
    from design import Given, design, schedule_delays, whatif
    from design.execution import Executor
    from design.twin import simulate
    from problems import Problem

    plant = control.ss([[0.0, 1.0], [0.0, -10.0]], [[0.0], [100.0]], np.eye(2), np.zeros((2, 1)))
    prob = Problem.from_arrays(
        plant,
        [[2.0, 0.1]],
        lines=[[0, 1]],
        box=[[0.0, 0.4]],
        inherent=[0.002],
        sample_period=0.001,
        state_names=["angle", "speed"],
        input_names=["voltage"],
        title=f"servo {MARKUP}",
        design={"constraints": {"max_re_sdom": -1.0}, "schedule": {"margin_samples": 2}},
        simulation={"duration": 1.0, "reference": {"angle": [0.5, 0.5]}},
    )
    m = stability_map(prob.system, prob.box_list)
    sched = schedule_delays(m, prob.system, prob.inherent, prob.sample_period, coarse=20)
    with Executor(workers=1) as ex:
        d = design(prob, Given(), executor=ex)
        w = whatif(prob, "alpha", [0.5, 1.0], ex)
    sim = simulate(prob, at=sched.tau)
    return prob, m, sched, d, w, sim


def test_schedule(servo):
    _, m, s, _, _, _ = servo
    _short(repr(s), "Schedule(")
    t = _text(s._repr_html_())
    assert f"{s.re_sdom:.4g}" in t and f"[{s.tau[0]:.4g}]" in t
    assert f"safe against a jitter of (samples) {s.safe_margin_samples}" in t
    ax = _axes()
    assert s.plot(ax, stability=m) is ax
    _legend_inside(ax)
    labels = [x.get_text() for x in ax.get_legend().get_texts()]
    assert "stable" in labels and "inherent delays" in labels  # one legend for map and move
    # the scheduled point carries its jitter (safe_margin_samples samples) as an error bar
    (seg,) = ax.containers[0].lines[2][0].get_segments()
    half = s.safe_margin_samples * s.sample_period
    assert np.allclose(seg[:, 0], [s.tau[0] - half, s.tau[0] + half])


def test_design_and_candidate(servo):
    prob, _, _, d, _, _ = servo
    b = d.best
    _short(repr(d), "DesignResult(")
    _short(repr(b), "Candidate(")
    for h in (d._repr_html_(), b._repr_html_()):
        assert "<b>" not in h
    assert "servo &lt;b&gt;x&lt;/b&gt;" in d._repr_html_()
    t = _text(d._repr_html_())
    assert f"{b.scheduled_re_sdom:.4g}" in t and f"{b.stable_area:.4g}" in t
    assert d.status.value in t and f"candidates {len(d.candidates)}" in t
    tb = _text(b._repr_html_())
    assert "max_re_sdom <= -1" in tb and "(met)" in tb
    ax = _axes()
    assert d.plot(ax) is ax
    _legend_inside(ax)
    dots = [ln for ln in ax.lines if ln.get_marker() == "o" and ln.get_markersize() == 6]
    x = np.concatenate([ln.get_xdata() for ln in dots])
    assert np.allclose(sorted(x), sorted(c.scheduled_re_sdom for c in d.candidates))


def test_whatif(servo):
    _, _, _, _, w, _ = servo
    _short(repr(w), "WhatIfResult(alpha")
    h = w._repr_html_()
    assert "<b>" not in h and "&lt;b&gt;" in h
    t = _text(h)
    for r in w.rows:
        assert f"{r.scheduled_re_sdom:.4g}" in t and r.status.value in t


def test_simulation(servo):
    _, _, _, _, _, sim = servo
    _short(repr(sim), "Simulation(")
    h = sim._repr_html_()
    assert "<b>" not in h
    t = _text(h)
    rms = sim.metrics["angle"]["tracking_rms"]
    assert f"angle: tracking rms (rad) {rms:.4g}" in t or f"angle: tracking rms {rms:.4g}" in t
    ax = _axes()
    assert sim.plot(ax=ax) is ax
    _legend_inside(ax)
    (line,) = [ln for ln in ax.lines if ln.get_label() == "angle"]
    assert np.array_equal(line.get_ydata(), sim.state[:, 0])


def test_two_delay_schedule_over_its_map(plane):
    """The move in the delay plane: from the inherent point to the scheduled one, the jitter
    square of half-width safe_margin_samples samples around it, over the map's pockets."""
    from matplotlib.patches import Rectangle

    from design import schedule_delays

    s, m, _ = plane
    sc = schedule_delays(m, s, [0.1, 0.1], 0.1, margin_samples=1, coarse=20)
    assert sc.feasible
    ax = _axes()
    assert sc.plot(ax, stability=m) is ax
    _legend_inside(ax)
    (sq,) = [p for p in ax.patches if isinstance(p, Rectangle)]
    h = sc.safe_margin_samples * sc.sample_period
    assert np.allclose(sq.get_xy(), np.array(sc.tau) - h) and sq.get_width() == pytest.approx(2 * h)
    (arrow,) = ax.texts  # the annotation drawn from the inherent to the scheduled point
    assert np.allclose(arrow.xy, sc.tau) and np.allclose(arrow.xyann, sc.inherent)
    assert len(ax.patches) == len(m.pockets) + 1
