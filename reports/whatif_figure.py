"""The figure of a what-if study (:func:`design.studies.whatif.whatif`), drawn from its result.

Three panels share the varied parameter as x axis: the stable-pocket area in the delay box
(s^2), the pocket count, and Re s_dom at the scheduled point (1/s). A point's status is told by
its marker shape (filled circle: feasible; open square: schedulable but violating a constraint;
cross: no safe scheduled point), so the figure reads in greyscale; the problem's own value of
the parameter is a vertical dash-dot line. Nothing here computes a number not in the result.
"""

from __future__ import annotations

import matplotlib as mpl
import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from .figures import STYLE, save
from .labels import area_label, parameter_label, re_label

__all__ = ["whatif_figure", "whatif_grid_figure"]

_MARK = {
    "feasible": dict(marker="o", ms=5, mfc="0.0", mec="0.0", ls="none", label="feasible"),
    "infeasible": dict(
        marker="s",
        ms=5,
        mfc="1.0",
        mec="0.0",
        mew=1.0,
        ls="none",
        label="schedulable, violates a constraint",
    ),
    "unschedulable": dict(
        marker="x", ms=6, color="0.0", mew=1.2, ls="none", label="no safe scheduled point"
    ),
    "inconclusive": dict(
        marker="D",
        ms=5,
        mfc="1.0",
        mec="0.45",
        mew=1.0,
        ls="none",
        label="map inconclusive (not graded)",
    ),
}


def _xlabel(result) -> str:
    return parameter_label(result["kind"], result["entry"])


def whatif_figure(result, path, title: str = "", units=None):
    """Draw a what-if result: pocket area, pocket count and scheduled Re s_dom against the value.

    Parameters
    ----------
    result : dict
        The result of :func:`design.studies.whatif.whatif` (or its JSON): ``kind``, ``entry``,
        ``name``, ``current`` and ``rows`` with ``value``, ``status``, ``stable_area``,
        ``pockets`` and ``scheduled_re_sdom`` (None where nothing was scheduled).
    path : str or pathlib.Path
        PNG or SVG file, written atomically (:func:`reports.figures.save`).
    units : problems.units.Units or its plain data, optional
        The problem's units, for the labels (None: seconds).
    title : str, optional
        The figure's title.

    Returns
    -------
    path
        ``path``, once written.

    Raises
    ------
    ValueError
        When the result has no rows.
    """
    rows = list(result["rows"])
    if not rows:
        raise ValueError("the what-if result has no rows to draw")
    x = [r["value"] for r in rows]
    with mpl.rc_context(STYLE):
        named = sorted({k for r in rows for k in r.get("points", {})})
        if named:
            fig = Figure(figsize=(6.2, 8.8))
            (ax_a, ax_n, ax_r, ax_p) = fig.subplots(4, 1, sharex=True)
        else:
            fig = Figure(figsize=(6.2, 6.8))
            (ax_a, ax_n, ax_r) = fig.subplots(3, 1, sharex=True)
            ax_p = None
        ax_a.plot(x, [r["stable_area"] for r in rows], color="0.55", lw=1.0, zorder=1)
        if all(r["stable_area"] is None for r in rows):
            ax_a.text(
                0.5,
                0.5,
                "no exact map for three or more delays: no stable area\n"
                "(the rows are graded by certified roots on the sample grid)",
                transform=ax_a.transAxes,
                ha="center",
                va="center",
                fontsize=8,
            )
            ax_a.set_yticks([])
        ax_n.plot(x, [r["pockets"] for r in rows], color="0.55", lw=1.0, zorder=1)
        sched = [
            (r["value"], r["scheduled_re_sdom"]) for r in rows if r["scheduled_re_sdom"] is not None
        ]
        if sched:
            ax_r.plot(*zip(*sched), color="0.55", lw=1.0, zorder=1)
        for status, style in _MARK.items():
            pts = [r for r in rows if r["status"] == status]
            ax_a.plot([r["value"] for r in pts], [r["stable_area"] for r in pts], zorder=3, **style)
            ax_n.plot(
                [r["value"] for r in pts],
                [r["pockets"] for r in pts],
                zorder=3,
                **{**style, "label": None},
            )
            have = [r for r in pts if r["scheduled_re_sdom"] is not None]
            ax_r.plot(
                [r["value"] for r in have],
                [r["scheduled_re_sdom"] for r in have],
                zorder=3,
                **{**style, "label": None},
            )
            none = [r for r in pts if r["scheduled_re_sdom"] is None]
            if none:  # nothing scheduled: a cross at the foot of the Re s_dom panel
                ax_r.plot(
                    [r["value"] for r in none],
                    [0.07] * len(none),
                    zorder=3,
                    transform=ax_r.get_xaxis_transform(),
                    **{**style, "label": "no scheduled point (drawn at the foot)"},
                )
        ax_r.axhline(0.0, color="0.0", lw=0.8, ls=":", zorder=0)
        ax_r.plot([], [], color="0.0", lw=0.8, ls=":", label=r"Re $s_\mathrm{dom}$ = 0")
        cur = result["current"]
        lo, hi = min(x), max(x)
        inside = lo <= cur <= hi
        cur_label = f"problem's value {result['name']} = {cur:.4g}"
        if not inside:
            cur_label += " (outside the range)"
        if ax_p is not None:
            # Re s_dom at the named points (certified roots): where a point turns stable
            dashes = ["-", "--", "-.", ":"]
            for k, nm in enumerate(named):
                ys = [
                    r["points"][nm]["re_sdom"] if nm in r.get("points", {}) else None for r in rows
                ]
                ax_p.plot(
                    [xv for xv, y in zip(x, ys) if y is not None],
                    [y for y in ys if y is not None],
                    color=f"{0.15 * (k % 4):.2f}",
                    ls=dashes[(k // 4) % 4],
                    lw=1.1,
                    marker=".",
                    ms=3,
                    label=nm,
                )
            ax_p.axhline(0.0, color="0.0", lw=0.8, ls=":", zorder=0)
            ax_p.set_ylabel(re_label(units, "at named points"))
            ax_p.legend(loc="best", fontsize=6, ncol=4, framealpha=0.9)
        axes = (ax_a, ax_n, ax_r) + ((ax_p,) if ax_p is not None else ())
        for ax in axes:
            if inside:
                ax.axvline(cur, color="0.25", lw=1.0, ls="-.", zorder=2)
        ax_a.plot([], [], color="0.25", lw=1.0, ls="-.", label=cur_label)
        ax_a.set_ylabel(area_label(units))
        ax_n.set_ylabel("pocket count")
        ax_n.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax_n.set_ylim(bottom=-0.3, top=max(r["pockets"] for r in rows) + 0.7)
        ax_r.set_ylabel(re_label(units, "at scheduled point"))
        axes[-1].set_xlabel(_xlabel(result))
        pad = 0.03 * (hi - lo) if hi > lo else 0.5
        ax_r.set_xlim(lo - pad, hi + pad)
        ax_a.legend(loc="best", fontsize=7, framealpha=0.9)
        ax_r.legend(loc="best", fontsize=7, framealpha=0.9)
        if title:
            ax_a.set_title(title, fontsize=9)
        fig.align_ylabels(axes)
        save(fig, path)
    return path


def whatif_grid_figure(result, path, title: str = "", units=None):
    """Heat maps of a two-parameter what-if (:func:`design.studies.whatif.whatif_grid`).

    Two panels over the grid of the two parameters: the stable-pocket area (s^2) with the pocket
    count written in each cell, and Re s_dom at the scheduled point (1/s; blank where nothing
    was scheduled). The problem's own values are marked with a cross. Labels in the problem's
    ``units`` (None: seconds).
    """
    va, vb = result["grid"]
    rows = result["rows"]
    if not rows:
        raise ValueError("the what-if result has no rows to draw")
    area = np.array([r["stable_area"] for r in rows], float).reshape(len(va), len(vb))
    npk = np.array([r["pockets"] for r in rows], int).reshape(len(va), len(vb))
    re = np.array(
        [np.nan if r["scheduled_re_sdom"] is None else r["scheduled_re_sdom"] for r in rows], float
    ).reshape(len(va), len(vb))
    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(9.0, 3.8))
        (ax_a, ax_r) = fig.subplots(1, 2)
        ext = dict(shading="nearest")
        im = ax_a.pcolormesh(vb, va, area, cmap="Greys", **ext)
        fig.colorbar(im, ax=ax_a, label=area_label(units))
        if area.size <= 400:
            for i, a in enumerate(va):
                for j, b in enumerate(vb):
                    ax_a.text(
                        b,
                        a,
                        str(npk[i, j]),
                        ha="center",
                        va="center",
                        fontsize=6,
                        color="0.0" if area[i, j] < 0.6 * np.nanmax(area) else "1.0",
                    )
        im2 = ax_r.pcolormesh(vb, va, np.ma.masked_invalid(re), cmap="viridis", **ext)
        fig.colorbar(im2, ax=ax_r, label=re_label(units, "at scheduled point"))
        cur = result["current"]
        for ax in (ax_a, ax_r):
            ax.plot(
                [cur[1]],
                [cur[0]],
                marker="x",
                color="red",
                ms=8,
                mew=1.5,
                ls="none",
                label="problem's values",
            )
            ax.set_xlabel(parameter_label(result["kinds"][1], result["entries"][1]), fontsize=7)
            ax.set_ylabel(parameter_label(result["kinds"][0], result["entries"][0]), fontsize=7)
        ax_a.set_title("area (numbers: pocket count)", fontsize=8)
        ax_r.set_title("scheduled Re s_dom", fontsize=8)
        ax_a.legend(loc="best", fontsize=6)
        if title:
            fig.suptitle(title, fontsize=9)
        fig.tight_layout()
        save(fig, path)
    return path
