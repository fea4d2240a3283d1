"""Drawings of design's results for notebooks: a schedule and a design, into a given Axes.

:meth:`design.scheduling.schedule.Schedule.plot` and
:meth:`design.grading.results.DesignResult.plot` draw with these functions (they import them when
they draw: :mod:`reports` only presents and never imports :mod:`design`, so the objects are read
by attribute). As the map drawings of
:mod:`ctcr.display`, each draws only into the Axes it is given, with its legend inside that Axes
and nothing added to the figure, and returns the Axes; without one it makes a new
:class:`matplotlib.figure.Figure` and returns that. Every number drawn is read from the result.
"""

from __future__ import annotations

import numpy as np
from matplotlib.patches import Rectangle

from ctcr.display import new_axes

__all__ = ["plot_design", "plot_schedule"]


def plot_schedule(s, ax=None, stability=None):
    """Draw a schedule: inherent and scheduled delays, the move between them and the jitter
    square (half-width ``safe_margin_samples`` samples) around the scheduled point.

    ``stability`` (a stability map with ``plot(ax)``) is drawn first, under the move. One
    delay: both points on the delay axis; two: the move in the delay plane; three or more:
    each line's inherent and scheduled delay against the line's number.
    """
    inh = np.asarray(s.inherent, float)
    m = inh.size
    if stability is not None:
        drawn = stability.plot(ax)
        ax = drawn if ax is not None else drawn.axes[0]
        out = ax if drawn is ax else drawn
    else:
        ax, out = new_axes(ax, (5.5, 4.5) if m == 2 else (6.0, 2.4))
    tau = None if s.tau is None else np.asarray(s.tau, float)
    half = (s.safe_margin_samples or 0) * s.sample_period
    handles = []
    if m == 2:
        (h,) = ax.plot(*inh, "s", mfc="k", mec="k", ms=6, label="inherent delays")
        handles.append(h)
        if tau is not None:
            ax.annotate("", xy=tau, xytext=inh, arrowprops={"arrowstyle": "->", "lw": 1.2})
            (h,) = ax.plot(*tau, "D", mfc="w", mec="k", ms=6, label="scheduled delays")
            handles.append(h)
            if half > 0:
                sq = Rectangle(tau - half, 2 * half, 2 * half, fill=False, ec="k", lw=0.7)
                sq.set_label(f"jitter of {s.safe_margin_samples} sample(s)")
                ax.add_patch(sq)
                handles.append(sq)
        if stability is None:
            ax.set_xlabel("tau1 (s)")
            ax.set_ylabel("tau2 (s)")
    else:
        x = np.arange(1, m + 1) if m > 2 else inh
        y = inh if m > 2 else np.full(1, 0.5)
        (h,) = ax.plot(x, y, "s", mfc="k", mec="k", ms=6, label="inherent delays", ls="none")
        handles.append(h)
        if tau is not None:
            xs = np.arange(1, m + 1) if m > 2 else tau
            ys = tau if m > 2 else np.full(1, 0.5)
            kw = {"yerr": half} if m > 2 else {"xerr": half}
            eb = ax.errorbar(xs, ys, fmt="D", mfc="w", mec="k", ecolor="k", ms=6, **kw)
            eb.set_label(
                "scheduled delays"
                + (f" (jitter of {s.safe_margin_samples} sample(s))" if half > 0 else "")
            )
            handles.append(eb)
        if m > 2:
            ax.set_xticks(np.arange(1, m + 1))
            ax.set_xlabel("delay line")
            ax.set_ylabel("delay (s)")
        elif stability is None:
            ax.set_yticks([])
            ax.set_xlabel("delay tau (s)")
    if tau is None:
        ax.set_title(f"no safe point: {s.reason}"[:80], fontsize=8)
    elif s.re_sdom is not None:
        ax.set_title(f"+{list(s.samples_added)} samples, Re s_dom {s.re_sdom:.4g} 1/s", fontsize=9)
    old = ax.get_legend()
    if old is not None:  # the map's legend: one legend holds both
        handles = list(old.legend_handles) + handles
        old.remove()
    ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.9)
    return out


#: marker of a candidate by its status group (found, not found, unverified)
_MARKS = {
    "found": {"marker": "o", "mfc": "k", "mec": "k"},
    "not found": {"marker": "x", "color": "k"},
    "unverified": {"marker": "s", "mfc": "none", "mec": "0.4"},
}


def plot_design(d, ax=None):
    """Draw a design's candidates: Re s_dom at each one's operating point against its stable
    measure (the score where no candidate has an exact map), one marker per status group, the
    chosen candidate ringed. Candidates without an operating point are counted in the title."""
    ax, out = new_axes(ax, (5.5, 4.2))
    cands = list(d.candidates)
    measured = any(c.stable_area is not None for c in cands)
    unit = next((c.measure_unit for c in cands if c.measure_unit), None)
    placed = [c for c in cands if c.scheduled_re_sdom is not None]
    for group, style in _MARKS.items():
        cs = [c for c in placed if c.status.group.value == group]
        if not cs:
            continue
        x = [c.scheduled_re_sdom for c in cs]
        y = [(c.stable_area if measured else c.score) for c in cs]
        ax.plot(x, y, ls="none", ms=6, label=f"{group} ({len(cs)})", **style)
    b = d.best
    if b is not None and b.scheduled_re_sdom is not None:
        yb = b.stable_area if measured else b.score
        ax.plot(
            b.scheduled_re_sdom, yb, "o", mfc="none", mec="k", ms=14, label=f"chosen: {b.label}"
        )
    ax.set_xlabel("Re s_dom at the operating point (1/s)")
    ax.set_ylabel(f"stable measure ({unit})" if measured and unit else "score")
    missing = len(cands) - len(placed)
    ax.set_title(
        f"{d.kind or 'design'}: {d.status.value}"
        + (f"; {missing} without an operating point" if missing else ""),
        fontsize=9,
    )
    if placed:
        ax.legend(loc="best", fontsize=7, framealpha=0.9)
    return out
