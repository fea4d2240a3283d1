"""How ctcr's results show themselves in a notebook: HTML tables and matplotlib drawings.

:func:`html_table` is the two-column table every ``_repr_html_`` of the workbench writes (every
string escaped); :func:`map_html`, :func:`dominant_html` and :func:`roots_html` fill it for the
maps and the rightmost roots. :func:`plot_map`, :func:`plot_dominant` and :func:`plot_roots` draw
them into a matplotlib ``Axes``: each draws only into the Axes it is given (its legend and any
colour bar inside that Axes, nothing added to the figure), and returns it; without one it makes a
new :class:`matplotlib.figure.Figure` (no pyplot, no backend chosen) and returns that, which a
notebook shows.

matplotlib is imported inside the drawing functions: ctcr itself needs numpy, scipy and shapely
only, and matplotlib is loaded when something is drawn.
"""

from __future__ import annotations

from html import escape

import numpy as np

__all__ = [
    "dominant_html",
    "grid_table",
    "html_table",
    "map_html",
    "new_axes",
    "plot_dominant",
    "plot_map",
    "plot_roots",
    "roots_html",
]

#: How many roots a roots table lists (the rightmost first); the rest are counted.
ROOTS_SHOWN = 8


def _cell(v) -> str:
    """A value as table text: floats to 4 significant digits, tuples and lists of them alike."""
    if v is None:
        return "—"
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.4g}"
    if isinstance(v, complex):
        return f"{v.real:.4g} {'+' if v.imag >= 0 else '-'} {abs(v.imag):.4g}i"
    if isinstance(v, (list, tuple, np.ndarray)):
        return "[" + ", ".join(_cell(x) for x in v) + "]"
    return str(v)


def html_table(title: str, rows) -> str:
    """A two-column HTML table of ``(label, value)`` rows under the caption ``title``.

    Every label and value is escaped (a title or a name holding markup shows as text); numbers
    are written to 4 significant digits. Rows whose label is None are left out.
    """
    body = "".join(
        f"<tr><th style='text-align:left'>{escape(str(k))}</th><td>{escape(_cell(v))}</td></tr>"
        for k, v in rows
        if k is not None
    )
    return f"<table><caption>{escape(str(title))}</caption>{body}</table>"


def grid_table(title: str, headings, rows) -> str:
    """An HTML table with one heading per column and one row per entry of ``rows`` (each a
    sequence of values, as :func:`html_table` writes them); everything escaped."""
    head = "".join(f"<th>{escape(str(h))}</th>" for h in headings)
    body = "".join(
        "<tr>" + "".join(f"<td>{escape(_cell(v))}</td>" for v in r) + "</tr>" for r in rows
    )
    return (
        f"<table><caption>{escape(str(title))}</caption><thead><tr>{head}</tr></thead>"
        f"<tbody>{body}</tbody></table>"
    )


# ---------------------------------------------------------------- HTML of the results


def map_html(m) -> str:
    """The table of a stability map (two delays: pockets; one delay: stable intervals)."""
    if m.delays == 1:
        rows = [
            ("delay box (s)", [m.lo, m.hi]),
            ("unstable roots at zero delay", m.unstable_roots_at_origin),
            ("stable intervals (s)", [list(iv) for iv in m.stable_intervals] or "none"),
            ("stable length (s)", m.stable_length),
            ("crossings in the box", len(m.crossings)),
            ("a root at s = 0 for every delay" if m.zero_root else None, True),
        ]
        rows += [(f"remark {i + 1}", r) for i, r in enumerate(m.remarks)]
        return html_table("Stability map, one delay (CTCR)", rows)
    names = list(m.system.names)
    rows = [
        (f"box of {', '.join(names)} (s)", [[a, b] for a, b in zip(m.lo, m.hi)]),
        ("unstable roots at zero delay", m.unstable_roots_at_origin),
        ("stable pockets", len(m.pockets)),
        ("stable area (s^2)", m.stable_area),
        ("crossing-curve pieces", len(m.curves)),
        ("a root at s = 0 for every delay" if m.zero_root else None, True),
    ]
    rows += [
        (f"pocket {i + 1}: area (s^2), interior point (s)", [p.area, list(p.point)])
        for i, p in enumerate(m.pockets)
    ]
    rows += [(f"remark {i + 1}", r) for i, r in enumerate(m.remarks)]
    return html_table("Stability map, two delays (CTCR)", rows)


def _least(dm):
    """(Re s_dom, tau1, tau2) of the grid point with the least Re s_dom; None if none."""
    real = np.asarray(dm.real, float)
    if not np.isfinite(real).any():
        return None
    i, j = np.unravel_index(np.nanargmin(real), real.shape)
    return float(real[i, j]), float(dm.tau1[i]), float(dm.tau2[j])


def dominant_html(dm) -> str:
    """The table of a dominant-root map: the grid, its least Re s_dom and where."""
    least = _least(dm)
    stable = int(np.sum((np.asarray(dm.unstable_roots) == 0) & ~np.asarray(dm.boundary)))
    rows = [
        ("grid (tau1 x tau2 points)", f"{dm.tau1.size} x {dm.tau2.size}"),
        ("tau1 range (s)", [dm.tau1[0], dm.tau1[-1]]),
        ("tau2 range (s)", [dm.tau2[0], dm.tau2[-1]]),
        ("least Re s_dom (1/s)", None if least is None else least[0]),
        ("at (tau1, tau2) (s)", None if least is None else list(least[1:])),
        ("stable grid points (CTCR count 0, off the boundary)", stable),
        ("points with a certified rightmost root", int(np.sum(dm.certified))),
        ("collocation size N", dm.N),
    ]
    rows += [(f"note {i + 1}", n) for i, n in enumerate(dm.notes)]
    return html_table("Dominant-root map", rows)


def roots_html(r) -> str:
    """The table of a set of rightmost roots at one delay point."""
    shown = [complex(z) for z in r.roots[:ROOTS_SHOWN]]
    rows = [
        ("delays (s)", list(r.tau)),
        ("status", str(r.status)),
        ("certified (no root right of the cut missing)", r.certified),
        ("s_dom (1/s)", r.dominant if r.roots.size else None),
        ("unstable roots", r.unstable_count()),
        ("every root right of Re s = (1/s)", r.cut),
        ("counted there (argument principle)", r.counted),
        ("collocation size N", r.N),
    ]
    rows += [(f"root {k + 1} (1/s)", z) for k, z in enumerate(shown)]
    if r.roots.size > ROOTS_SHOWN:
        rows.append(("more roots", r.roots.size - ROOTS_SHOWN))
    return html_table("Rightmost characteristic roots", rows)


# ---------------------------------------------------------------- drawings


def new_axes(ax, figsize):
    """(axes, what to return): ``ax`` itself, or the Axes of a new Figure and that Figure."""
    if ax is not None:
        return ax, ax
    from matplotlib.figure import Figure  # lazy: matplotlib, only when something is drawn

    fig = Figure(figsize=figsize, layout="constrained")
    ax = fig.subplots()
    return ax, fig


def plot_map(m, ax=None, points=None):
    """Draw a stability map into ``ax``: stable pockets (or intervals) shaded, the crossing
    curves (or crossing delays) in black, ``points`` (``{name: tau}``) marked; the legend inside
    the Axes. Returns ``ax``, or a new Figure when ``ax`` is None."""
    from matplotlib.patches import Patch, PathPatch  # lazy: matplotlib, only when drawn
    from matplotlib.path import Path as MplPath  # lazy: as above

    single = m.delays == 1
    ax, out = new_axes(ax, (6.0, 2.0) if single else (5.5, 4.5))
    handles = [Patch(fc="0.82", ec="0.4", label="stable")]
    if single:
        for a, b in m.stable_intervals:
            ax.axvspan(a, b, color="0.82", lw=0)
        for c in m.crossings:
            ax.axvline(c.tau, color="k", lw=1.0, ls="-" if c.direction > 0 else "--")
        for sign, ls, word in ((1, "-", "destabilising"), (-1, "--", "stabilising")):
            if any((c.direction > 0) == (sign > 0) for c in m.crossings):
                (h,) = ax.plot([], [], "k" + ls, label=f"crossing, {word}")
                handles.append(h)
        ax.set_xlim(m.lo, m.hi)
        ax.set_ylim(0, 1)
        ax.set_yticks([])
        ax.set_xlabel("delay tau (s)")
        for name, tau in (points or {}).items():
            x = float(np.ravel(tau)[0])
            ax.plot(x, 0.5, "o", mfc="w", mec="k")
            ax.annotate(name, (x, 0.5), xytext=(3, 3), textcoords="offset points", fontsize=8)
    else:
        for p in m.pockets:
            rings = [np.asarray(p.polygon)] + [np.asarray(h) for h in p.holes]
            codes = np.concatenate(
                [[MplPath.MOVETO] + [MplPath.LINETO] * (len(r) - 1) for r in rings]
            )
            ax.add_patch(PathPatch(MplPath(np.vstack(rings), codes), fc="0.82", ec="0.4", lw=0.5))
        for c in m.curves:
            ax.plot(c.tau[:, 0], c.tau[:, 1], color="k", lw=0.8)
        (h,) = ax.plot([], [], "k-", lw=0.8, label="a root on the imaginary axis")
        handles.append(h)
        ax.set_xlim(m.lo[0], m.hi[0])
        ax.set_ylim(m.lo[1], m.hi[1])
        names = list(m.system.names)
        ax.set_xlabel(f"{names[0]} (s)")
        ax.set_ylabel(f"{names[1]} (s)")
        for name, tau in (points or {}).items():
            x, y = (float(t) for t in tau)
            ax.plot(x, y, "o", mfc="w", mec="k")
            ax.annotate(name, (x, y), xytext=(3, 3), textcoords="offset points", fontsize=8)
    ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.9)
    return out


def plot_dominant(dm, ax=None, points=None):
    """Draw a dominant-root map into ``ax``: Re s_dom shaded over the grid, the line
    Re s_dom = 0 thick, ``points`` marked, its colour bar in an inset of the same Axes.
    Returns ``ax``, or a new Figure when ``ax`` is None."""
    ax, out = new_axes(ax, (5.5, 4.5))
    z = np.ma.masked_invalid(np.asarray(dm.real, float).T)
    mesh = ax.pcolormesh(dm.tau1, dm.tau2, z, cmap="cividis", shading="nearest")
    handles = []
    if z.count() and z.min() < 0.0 < z.max():
        ax.contour(dm.tau1, dm.tau2, z, levels=[0.0], colors="k", linewidths=1.5)
        (h,) = ax.plot([], [], "k-", lw=1.5, label="Re s_dom = 0")
        handles.append(h)
    for name, tau in (points or {}).items():
        x, y = (float(t) for t in tau)
        ax.plot(x, y, "o", mfc="w", mec="k")
        ax.annotate(name, (x, y), xytext=(3, 3), textcoords="offset points", fontsize=8)
    cax = ax.inset_axes([0.92, 0.08, 0.03, 0.4])  # inside the Axes, ticks to its left
    bar = ax.figure.colorbar(mesh, cax=cax)
    cax.yaxis.set_ticks_position("left")
    cax.yaxis.set_label_position("left")
    bar.set_label("Re s_dom (1/s)", fontsize=7)
    bar.ax.tick_params(labelsize=6)
    ax.set_xlabel("tau1 (s)")
    ax.set_ylabel("tau2 (s)")
    if handles:
        ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.9)
    return out


def plot_roots(r, ax=None):
    """Draw rightmost roots in the complex plane into ``ax``: the roots, the dominant one
    ringed, the imaginary axis, and the line right of which every root is listed (when
    certified); the legend inside the Axes. Returns ``ax``, or a new Figure when ``ax`` is
    None."""
    ax, out = new_axes(ax, (5.0, 4.0))
    z = np.asarray(r.roots, complex)
    ax.axvline(0.0, color="k", lw=1.2, label="imaginary axis")
    if r.certified and np.isfinite(r.cut):
        ax.axvline(r.cut, color="0.5", lw=0.8, ls="--", label="every root right of here listed")
    ax.plot(z.real, z.imag, "x", color="k", ms=6, label=f"roots ({z.size})")
    if z.size:
        d = r.dominant
        ax.plot(d.real, d.imag, "o", mfc="none", mec="k", ms=11, label=f"s_dom = {_cell(d)}")
    ax.set_xlabel("Re s (1/s)")
    ax.set_ylabel("Im s (1/s)")
    ax.set_title(f"tau = {_cell(list(r.tau))} s", fontsize=9)
    ax.legend(loc="upper left", fontsize=7, framealpha=0.9)
    return out
