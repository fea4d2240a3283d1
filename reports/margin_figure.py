"""The speed-against-delay-margin figure: Re s_dom against the delay margin at a point.

Draws the plain data of the main job's ``result["margin_front"]`` (the sweep's points, the
non-dominated front, the chosen design) into a matplotlib Axes; computes nothing and leaves the
backend alone.
"""

from __future__ import annotations

import matplotlib as mpl
from matplotlib.figure import Figure

from .figures import STYLE, save

__all__ = ["draw_margin_front", "margin_front_figure"]


def draw_margin_front(ax, data: dict):
    """The sweep's points (grey), the non-dominated front (line) and the chosen design (ring),
    delay margin (ms) across, Re s_dom (1/s) up. Returns ``ax``."""
    pts = data["points"]
    ok = [i for i, c in enumerate(pts) if c.get("re_sdom") is not None]
    ax.scatter(
        [1e3 * pts[i]["delay_margin"] for i in ok],
        [pts[i]["re_sdom"] for i in ok],
        s=14,
        color="0.6",
        label="sweep points",
        zorder=2,
    )
    front = sorted((i for i in data.get("front", []) if i in ok), key=lambda i: pts[i]["re_sdom"])
    if front:
        ax.plot(
            [1e3 * pts[i]["delay_margin"] for i in front],
            [pts[i]["re_sdom"] for i in front],
            "-o",
            color="C0",
            ms=4,
            label=f"non-dominated ({len(front)})",
            zorder=3,
        )
    capped = [i for i in ok if pts[i].get("margin_capped")]
    if capped:
        ax.plot(
            [1e3 * pts[i]["delay_margin"] for i in capped],
            [pts[i]["re_sdom"] for i in capped],
            ">",
            color="C2",
            ms=8,
            label="margin reaches the look-up (at least)",
            zorder=4,
        )
    ch = data.get("chosen")
    if ch:
        ax.plot(
            1e3 * ch["delay_margin"],
            ch["re_sdom"],
            "o",
            mfc="none",
            mec="k",
            ms=11,
            label="chosen",
            zorder=5,
        )
    tau = data.get("tau")
    ax.set_xlabel("delay margin at the point (ms, half-width of the stable box)")
    ax.set_ylabel("Re s_dom (1/s)")
    if tau:
        ax.set_title(
            "Speed against delay margin at tau = (" + ", ".join(f"{t:g}" for t in tau) + ") s"
        )
    ax.grid(True, lw=0.3)
    ax.legend(fontsize="small")
    return ax


def margin_front_figure(data: dict, path, title: str = ""):
    """The figure of :func:`draw_margin_front` saved to ``path`` (PNG or SVG by extension)."""
    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(6.2, 4.2))
        ax = fig.subplots()
        draw_margin_front(ax, data)
        if title:
            ax.set_title(title)
        fig.tight_layout()
        save(fig, path)
    return path
