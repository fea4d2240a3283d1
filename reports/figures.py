"""Figures made for reading: labelled axes with units, legends, greyscale-safe colours.

(About 450 lines, above the project's usual 400: the five figures of the delay plane share
the pocket drawing, the inset and the labelling helpers, kept beside them.)

Every function takes a computed result and draws it; nothing here computes a number that is
not already in the result. The map figures draw into a given matplotlib ``Axes`` (``ax=``) and
return it, or make their own figure and write it to ``path``. Importing this module does not
select a matplotlib backend (own figures are ``matplotlib.figure.Figure`` objects, rendered by
the Agg canvas on saving), so a notebook's inline plots keep working.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import matplotlib as mpl
import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import PathPatch, Rectangle
from matplotlib.patches import Polygon as MplPolygon
from matplotlib.path import Path as MplPath

from .labels import area_label, as_units, delay_label, place_labels, re_label, region_labels

__all__ = [
    "alpha_scan_figure",
    "dominant_line_figure",
    "dominant_map_figure",
    "save",
    "schedule_figure",
    "stability_map_figure",
]

STYLE = {"figure.dpi": 110, "font.size": 9, "axes.grid": False, "savefig.bbox": "tight"}
# A pocket narrower than this fraction of the box (in either delay) gets a zoomed inset.
TINY = 0.06


def save(fig, path):
    """Save atomically (PNG or SVG by extension) and close the figure.

    The temporary file sits beside the real target (links resolved): a link stays a link, and
    the rename never crosses file systems.
    """
    path = Path(os.path.realpath(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    # ``.<name>.tmp<pid>.*``: the name the command line's cleaner recognises after a kill -9
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.name}.tmp{os.getpid()}.", suffix=path.suffix, dir=path.parent
    )
    os.close(fd)
    try:
        fig.savefig(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; publish as a normal file
        os.replace(tmp, path)
    finally:
        if getattr(fig, "number", None) is not None:  # a pyplot figure: release it
            import matplotlib.pyplot as plt  # lazy: pyplot is slow; a pyplot figure has it

            plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)


def _axes(ax, figsize):
    """(figure, axes, own): a new Figure when ``ax`` is None."""
    if ax is not None:
        return ax.figure, ax, False
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(), True


def _finish(fig, ax, own, path):
    if own:
        if path is None:
            return fig
        save(fig, path)
        return path
    return ax


def _pocket_patch(p, **kw):
    verts = [p.polygon] + list(p.holes)
    codes = []
    for ring in verts:
        c = np.full(len(ring), MplPath.LINETO)
        c[0] = MplPath.MOVETO
        codes.append(c)
    return PathPatch(MplPath(np.vstack(verts), np.concatenate(codes)), **kw)


def _draw_plane(ax, m, lw=0.7):
    for p in m.pockets:
        ax.add_patch(_pocket_patch(p, fc="0.80", ec="0.35", hatch="///", lw=0.5))
    for c in m.curves:
        ax.plot(c.tau[:, 0], c.tau[:, 1], color="k", lw=lw)


def _inset(ax, m, names):
    """A zoomed inset on the tiny pockets, placed in the emptiest corner of the axes."""
    span = np.asarray(m.hi) - np.asarray(m.lo)
    tiny = [
        p for p in m.pockets if np.any(np.ptp(p.polygon, axis=0) < TINY * np.maximum(span, 1e-300))
    ]
    if not tiny:
        return None
    lo = np.min([p.polygon.min(axis=0) for p in tiny], axis=0)
    hi = np.max([p.polygon.max(axis=0) for p in tiny], axis=0)
    size = np.maximum(hi - lo, 1e-3 * span)
    zlo = np.maximum(lo - 0.6 * size, m.lo)
    zhi = np.minimum(hi + 0.6 * size, m.hi)
    centre = ((lo + hi) / 2 - m.lo) / np.maximum(span, 1e-300)
    corners = {
        (0.60, 0.56): (0.8, 0.8),
        (0.05, 0.56): (0.2, 0.8),
        (0.60, 0.06): (0.8, 0.2),
        (0.05, 0.06): (0.2, 0.2),
    }
    where = max(corners, key=lambda k: np.hypot(*(np.array(corners[k]) - centre)))
    ins = ax.inset_axes([where[0], where[1], 0.35, 0.36])
    _draw_plane(ins, m, lw=0.9)
    ins.set_xlim(zlo[0], zhi[0])
    ins.set_ylim(zlo[1], zhi[1])
    ins.tick_params(labelsize=6)
    ins.set_title(f"zoom: {len(tiny)} small pocket{'s' if len(tiny) > 1 else ''}", fontsize=6)
    ax.indicate_inset_zoom(ins, edgecolor="0.3")
    return ins


def stability_map_figure(
    m,
    path=None,
    title: str = "",
    points: dict | None = None,
    ax=None,
    names=None,
    counts: bool = True,
    units=None,
):
    """The map: pockets shaded and hatched, curves drawn, named points marked.

    Parameters
    ----------
    m : StabilityMap or SingleDelayMap
    path : PNG or SVG file for an own figure (ignored with ``ax``; None returns the Figure).
    points : optional ``{name: tau}`` to mark; labels are placed so that they do not overlap.
    ax : matplotlib Axes to draw into; it is returned.
    names : the delays' names for the axes (default: the system's names).
    counts : label unstable regions with their number of unstable roots.
    units : the problem's :class:`~problems.units.Units` (or its plain data); None: seconds.
    """
    u = as_units(units)
    single = m.delays == 1  # a one-delay map (ctcr.single.SingleDelayMap)
    if names is None:
        names = ("tau",) if single else tuple(m.system.names)
    with mpl.rc_context(STYLE):
        fig, ax, own = _axes(ax, (6.2, 1.9) if single else (6.2, 4.8))
        if single:
            for a, b in m.stable_intervals:
                ax.axvspan(a, b, color="0.80", hatch="///", ec="0.45", lw=0)
            for c in m.crossings:
                ax.axvline(c.tau, color="k", lw=1.0, ls="-" if c.direction > 0 else "--")
            ax.set_xlim(m.lo, m.hi)
            ax.set_ylim(0, 1)
            ax.set_yticks([])
            ax.set_xlabel(delay_label(names[0], u))
            if counts:
                for a, b, n in m.intervals:
                    if n > 0 and b - a > 0.02 * (m.hi - m.lo):
                        ax.text(
                            (a + b) / 2,
                            0.5,
                            f"{n} unstable",
                            ha="center",
                            va="center",
                            fontsize=7,
                            bbox={"boxstyle": "round,pad=0.15", "fc": "w", "ec": "0.6", "lw": 0.5},
                        )
            if points:
                pts = {
                    k: (float(v[0]), 0.2) for k, v in points.items() if m.lo <= float(v[0]) <= m.hi
                }
                for x, y in pts.values():
                    ax.plot(x, y, "o", ms=4, mfc="w", mec="k", mew=1.0)
                place_labels(ax, pts, fontsize=8)
            ax.plot([], [], "k-", label="crossing, destabilising")
            ax.plot([], [], "k--", label="crossing, stabilising")
            ax.fill_between([], [], color="0.80", hatch="///", label="stable")
            ax.legend(
                loc="upper center", bbox_to_anchor=(0.5, -0.45), fontsize=7, ncol=3, frameon=False
            )
        else:
            _draw_plane(ax, m)
            ax.set_xlim(m.lo[0], m.hi[0])
            ax.set_ylim(m.lo[1], m.hi[1])
            ax.set_xlabel(delay_label(names[0], u))
            ax.set_ylabel(delay_label(names[1], u))
            avoid = []
            if counts:
                avoid = region_labels(ax, m.regions, np.prod(np.asarray(m.hi) - m.lo))
            if points:
                pts = {
                    k: tuple(map(float, v))
                    for k, v in points.items()
                    if m.lo[0] <= v[0] <= m.hi[0] and m.lo[1] <= v[1] <= m.hi[1]
                }
                for x, y in pts.values():
                    ax.plot(x, y, "o", ms=4, mfc="w", mec="k", mew=1.0)
                place_labels(ax, pts, fontsize=8, avoid=avoid)
            _inset(ax, m, names)
            ax.plot([], [], "k-", lw=0.7, label="root on the imaginary axis")
            ax.add_patch(
                MplPolygon(
                    [[0, 0]],
                    fc="0.80",
                    ec="0.35",
                    hatch="///",
                    label=f"stable ({len(m.pockets)} pocket"
                    f"{'s' if len(m.pockets) != 1 else ''}, "
                    f"area {m.stable_area:.4g} {u.area_tex})",
                )
            )
            if counts:
                ax.plot(
                    [], [], "s", ms=6, mfc="w", mec="0.5", label="n: unstable roots in the region"
                )
            ax.legend(
                loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=7, ncol=3, frameon=False
            )
        if title:
            ax.set_title(title, fontsize=9)
        return _finish(fig, ax, own, path)


def dominant_map_figure(
    tau1,
    tau2,
    real,
    path=None,
    title: str = "",
    points: dict | None = None,
    levels: int = 12,
    ax=None,
    names=None,
    units=None,
):
    """The rightmost root's real part over the delay plane (the paper's Figs. 7 and 8).

    Parameters
    ----------
    tau1, tau2 : 1-D arrays (the problem's time unit), the grid, increasing.
    real : 2-D array, ``real[j, i]`` = Re s_dom (inverse time unit) at ``(tau1[i], tau2[j])``;
        NaN where no root was computed (drawn blank).
    path : PNG or SVG file to write (ignored when ``ax`` is given).
    points : optional ``{name: (tau1, tau2)}`` to mark.
    ax : matplotlib Axes to draw into; it is returned.
    names : the two delays' names for the axes.
    units : the problem's :class:`~problems.units.Units` (or its plain data); None: seconds.

    Filled contours in 'cividis' (lightness rises monotonically, so the map reads in
    greyscale), labelled contour lines, and the stability boundary Re s_dom = 0 drawn thick.
    """
    t1 = np.asarray(tau1, dtype=float)
    t2 = np.asarray(tau2, dtype=float)
    z = np.asarray(real, dtype=float)
    if t1.ndim != 1 or t2.ndim != 1 or t1.size < 2 or t2.size < 2:
        raise ValueError(
            f"tau1 and tau2 must be 1-D grids of at least 2 values, got shapes "
            f"{t1.shape} and {t2.shape}"
        )
    if z.shape != (t2.size, t1.size):
        raise ValueError(
            f"real must have shape (len(tau2), len(tau1)) = {(t2.size, t1.size)}, got {z.shape}"
        )
    if not np.isfinite(z).any():
        raise ValueError("real has no finite value to draw")
    names = tuple(names) if names else ("tau1", "tau2")
    with mpl.rc_context(STYLE):
        fig, ax, own = _axes(ax, (6.2, 4.8))
        zm = np.ma.masked_invalid(z)
        cs = ax.contourf(t1, t2, zm, levels=levels, cmap="cividis")
        lines = ax.contour(t1, t2, zm, levels=cs.levels, colors="k", linewidths=0.3, alpha=0.6)
        ax.clabel(lines, lines.levels[::2], fontsize=6, fmt="%.2g")
        zmin, zmax = float(np.nanmin(z)), float(np.nanmax(z))
        if zmin < 0.0 < zmax:
            ax.contour(t1, t2, zm, levels=[0.0], colors="k", linewidths=1.6)
        ax.plot([], [], "k-", lw=1.6, label=r"Re $s_\mathrm{dom}$ = 0 (stability boundary)")
        cb = fig.colorbar(cs, ax=ax)
        cb.set_label(re_label(units))
        ax.set_xlim(t1[0], t1[-1])
        ax.set_ylim(t2[0], t2[-1])
        if points:
            pts = {
                k: tuple(map(float, v))
                for k, v in points.items()
                if t1[0] <= v[0] <= t1[-1] and t2[0] <= v[1] <= t2[-1]
            }
            for i, (p1, p2) in enumerate(pts.values()):
                ax.plot(
                    p1,
                    p2,
                    "o",
                    ms=4,
                    mfc="w",
                    mec="k",
                    mew=1.0,
                    label="named point" if i == 0 else None,
                )
            place_labels(ax, pts, fontsize=8, boxed=True)
        ax.set_xlabel(delay_label(names[0], units))
        ax.set_ylabel(delay_label(names[1], units))
        ax.legend(
            loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=7, ncol=2, frameon=False
        )
        if title:
            ax.set_title(title, fontsize=9)
        return _finish(fig, ax, own, path)


def dominant_line_figure(
    tau,
    real,
    path=None,
    title: str = "",
    points: dict | None = None,
    ax=None,
    name: str = "tau",
    intervals=(),
    units=None,
):
    """Re s_dom against one delay, stable intervals shaded, named points marked (labels in the
    problem's ``units``, None: seconds)."""
    t = np.asarray(tau, float)
    r = np.asarray(real, float)
    if t.ndim != 1 or r.shape != t.shape or t.size < 2:
        raise ValueError(
            f"tau and real must be 1-D of the same length >= 2, got {t.shape} and {r.shape}"
        )
    with mpl.rc_context(STYLE):
        fig, ax, own = _axes(ax, (6.2, 3.2))
        for a, b in intervals:
            ax.axvspan(a, b, color="0.88", lw=0)
        ax.plot(t, r, "k-", lw=1.0, label=r"Re $s_\mathrm{dom}$")
        ax.axhline(0.0, color="k", lw=1.4)
        ax.set_xlim(t[0], t[-1])
        if points:
            pts = {}
            for k, v in points.items():
                x = float(v[0])
                if t[0] <= x <= t[-1]:
                    y = float(np.interp(x, t, r))
                    ax.plot(x, y, "o", ms=4, mfc="w", mec="k", mew=1.0)
                    pts[k] = (x, y)
            place_labels(ax, pts, fontsize=8)
        ax.fill_between([], [], color="0.88", label="stable (CTCR)")
        ax.set_xlabel(delay_label(name, units))
        ax.set_ylabel(re_label(units))
        ax.legend(loc="best", fontsize=7, framealpha=0.9)
        if title:
            ax.set_title(title, fontsize=9)
        return _finish(fig, ax, own, path)


def alpha_scan_figure(
    alphas,
    areas,
    pockets,
    feasible,
    path,
    chosen=None,
    paper=None,
    title: str = "",
    measure: str | None = None,
    units=None,
):
    """Stable measure and region count against alpha (K' = alpha K), feasibility marked.

    ``measure`` labels the measure's axis (default: the stable area in the square of the
    problem's time unit, ``units``; None: seconds)."""
    u = as_units(units)
    if measure is None:
        measure = area_label(u, "stable area")
    alphas, areas = np.asarray(alphas, float), np.asarray(areas, float)
    pockets, feasible = np.asarray(pockets, int), np.asarray(feasible, bool)
    order = np.argsort(alphas)
    alphas, areas, pockets, feasible = alphas[order], areas[order], pockets[order], feasible[order]
    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(6.2, 4.4))
        a1, a2 = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": [2, 1]})
        a1.semilogy(alphas, areas, "-", color="0.5", lw=0.8)
        a1.semilogy(
            alphas[feasible],
            areas[feasible],
            "o",
            mfc="k",
            mec="k",
            ms=4,
            label="meets the constraints",
        )
        a1.semilogy(
            alphas[~feasible], areas[~feasible], "x", color="k", ms=5, label="violates a constraint"
        )
        a2.step(alphas, pockets, where="mid", color="k", lw=1.0)
        a2.plot(alphas, pockets, "o", ms=3, color="k")
        for ax in (a1, a2):
            if chosen is not None:
                ax.axvline(chosen, color="k", ls="--", lw=0.9)
            if paper is not None:
                ax.axvline(paper, color="0.5", ls=":", lw=1.2)
        a1.plot([], [], "k--", lw=0.9, label=f"chosen alpha = {chosen:.4g}" if chosen else "chosen")
        if paper is not None:
            a1.plot([], [], ":", color="0.5", lw=1.2, label=f"paper's alpha = {paper:g}")
        a1.set_ylabel(measure.replace(u.area, u.area_tex))
        a2.set_ylabel("pockets")
        a2.set_xlabel(r"gain scale $\alpha$ (K' = $\alpha$ K)")
        a2.yaxis.get_major_locator().set_params(integer=True)
        a1.legend(fontsize=7, loc="best")
        if title:
            a1.set_title(title, fontsize=9)
        save(fig, path)
    return path


def schedule_figure(
    m,
    moves,
    path=None,
    title: str = "",
    points: dict | None = None,
    ax=None,
    names=None,
    units=None,
):
    """The map with each scheduling move drawn as an arrow, inherent -> scheduled point.

    ``moves``: list of dicts with "inherent", "scheduled", "label" and "margin" (the time unit,
    half-width of the jitter square drawn around the scheduled point); ``units`` the problem's
    (None: seconds).
    """
    with mpl.rc_context(STYLE):
        fig, ax, own = _axes(ax, (6.2, 4.8))
        stability_map_figure(
            m, None, title=title, points=points, ax=ax, names=names, counts=False, units=units
        )
        labels = {}
        for mv in moves:
            (x0, y0), (x1, y1) = mv["inherent"], mv["scheduled"]
            ax.annotate(
                "",
                xy=(x1, y1),
                xytext=(x0, y0),
                arrowprops={"arrowstyle": "->", "color": "k", "lw": 1.2},
            )
            ax.plot(x0, y0, "s", ms=4, mfc="k", mec="k")
            ax.plot(x1, y1, "D", ms=4, mfc="w", mec="k")
            h = mv.get("margin", 0.0)
            if h:
                ax.add_patch(Rectangle((x1 - h, y1 - h), 2 * h, 2 * h, fill=False, lw=0.6, ec="k"))
            if mv.get("label"):
                labels[mv["label"]] = (x1, y1)
        place_labels(ax, labels, fontsize=7)
        ax.plot([], [], "s", ms=4, mfc="k", mec="k", label="inherent delays")
        ax.plot([], [], "D", ms=4, mfc="w", mec="k", label="scheduled delays")
        ax.legend(
            loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=7, ncol=3, frameon=False
        )
        return _finish(fig, ax, own, path)
