"""The speed-against-tracking figure: Re s_dom against the twin's RMS cart error.

Draws the plain data of :meth:`design.search.front.ParetoResult.to_dict` into a given
matplotlib Axes; computes nothing and leaves the backend alone.
"""

from __future__ import annotations

import matplotlib as mpl
from matplotlib.figure import Figure

from .figures import STYLE, save

__all__ = ["draw_pareto", "pareto_figure"]


def draw_pareto(ax, data: dict, chosen: int | None = None):
    """Candidates (grey), the non-dominated front (line), the tracking bound (dashed) and the
    best Re s_dom meeting it (star); ``chosen`` an index to ring as the chosen design.

    Returns ``ax``.
    """
    cands = data["candidates"]
    ok = [
        i
        for i, c in enumerate(cands)
        if c.get("rms_x_m") is not None and c.get("re_sdom") is not None
    ]
    xs = [1e3 * cands[i]["rms_x_m"] for i in ok]
    ys = [cands[i]["re_sdom"] for i in ok]
    ax.scatter(xs, ys, s=14, color="0.6", label="candidates", zorder=2)
    front = [i for i in data.get("front", []) if i in ok]
    if front:
        f = sorted(front, key=lambda i: cands[i]["rms_x_m"])
        ax.plot(
            [1e3 * cands[i]["rms_x_m"] for i in f],
            [cands[i]["re_sdom"] for i in f],
            "-o",
            color="C0",
            ms=4,
            label="non-dominated",
            zorder=3,
        )
    bx = data.get("bound_x_m")
    if bx is not None:
        ax.axvline(1e3 * bx, color="C3", ls="--", lw=1, label=f"bound {1e3 * bx:.0f} mm")
    b = data.get("best_meeting")
    if b is not None:
        c = cands[b]
        ax.plot(
            1e3 * c["rms_x_m"],
            c["re_sdom"],
            "*",
            color="C3",
            ms=12,
            zorder=4,
            label=f"best within bound: {c['re_sdom']:.3f} 1/s",
        )
    if chosen is not None and chosen in ok:
        c = cands[chosen]
        ax.plot(
            1e3 * c["rms_x_m"],
            c["re_sdom"],
            "o",
            mfc="none",
            mec="k",
            ms=11,
            label="chosen",
            zorder=5,
        )
    tau = data.get("tau")
    ax.set_xlabel("RMS cart tracking error on the twin (mm)")
    ax.set_ylabel("Re s_dom (1/s)")
    if tau:
        ax.set_title(f"Speed against tracking at tau = ({tau[0]:g}, {tau[1]:g}) s")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize="small")
    return ax


def pareto_figure(data: dict, path, chosen: int | None = None, title: str = ""):
    """The figure of :func:`draw_pareto` saved to ``path`` (PNG or SVG by extension)."""
    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(6.2, 4.2))
        ax = fig.subplots()
        draw_pareto(ax, data, chosen)
        if title:
            ax.set_title(title)
        fig.tight_layout()
        save(fig, path)
    return path
