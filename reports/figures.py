"""Figures made for reading: labelled axes with units, legends, greyscale-safe colours.

Every function takes a computed result and draws it; nothing here computes a number that is
not already in the result.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Polygon as MplPolygon  # noqa: E402
from matplotlib.path import Path as MplPath  # noqa: E402
from matplotlib.patches import PathPatch  # noqa: E402

__all__ = ["stability_map_figure", "save"]

STYLE = {"figure.dpi": 110, "font.size": 9, "axes.grid": False, "savefig.bbox": "tight"}


def save(fig, path):
    """Save atomically (PNG or SVG by extension) and close the figure."""
    from pathlib import Path
    import os
    import tempfile
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        fig.savefig(tmp)
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        if os.path.exists(tmp):
            os.unlink(tmp)


def _pocket_patch(p, **kw):
    verts = [p.polygon] + list(p.holes)
    codes = []
    for ring in verts:
        c = np.full(len(ring), MplPath.LINETO)
        c[0] = MplPath.MOVETO
        codes.append(c)
    return PathPatch(MplPath(np.vstack(verts), np.concatenate(codes)), **kw)


def stability_map_figure(m, path, title: str = "", points: dict | None = None, ax=None):
    """The map: pockets shaded and hatched, curves drawn, named points marked."""
    from ctcr.single import SingleDelayMap
    with plt.rc_context(STYLE):
        own = ax is None
        if own:
            fig, ax = plt.subplots(figsize=(6.2, 4.6) if not isinstance(m, SingleDelayMap)
                                   else (6.2, 1.8))
        else:
            fig = ax.figure
        if isinstance(m, SingleDelayMap):
            for a, b in m.stable_intervals:
                ax.axvspan(a, b, color="0.80", hatch="///", ec="0.45", lw=0)
            for c in m.crossings:
                ax.axvline(c.tau, color="k", lw=1.0, ls="-" if c.direction > 0 else "--")
            ax.set_xlim(m.lo, m.hi)
            ax.set_yticks([])
            ax.set_xlabel(r"delay $\tau$ (s)")
            ax.plot([], [], "k-", label="crossing, destabilising")
            ax.plot([], [], "k--", label="crossing, stabilising")
            ax.fill_between([], [], color="0.80", hatch="///", label="stable")
            ax.legend(loc="upper right", fontsize=7, ncol=3)
        else:
            for p in m.pockets:
                ax.add_patch(_pocket_patch(p, fc="0.80", ec="0.35", hatch="///", lw=0.5))
            for c in m.curves:
                ax.plot(c.tau[:, 0], c.tau[:, 1], color="k", lw=0.7)
            if points:
                for name, (t1, t2) in points.items():
                    if m.lo[0] <= t1 <= m.hi[0] and m.lo[1] <= t2 <= m.hi[1]:
                        ax.plot(t1, t2, "o", ms=4, mfc="w", mec="k", mew=1.0)
                        ax.annotate(name, (t1, t2), xytext=(4, 3), textcoords="offset points",
                                    fontsize=8)
            ax.set_xlim(m.lo[0], m.hi[0])
            ax.set_ylim(m.lo[1], m.hi[1])
            ax.set_xlabel(r"$\tau_1$ (s)")
            ax.set_ylabel(r"$\tau_2$ (s)")
            ax.plot([], [], "k-", lw=0.7, label="root on the imaginary axis")
            ax.add_patch(MplPolygon([[0, 0]], fc="0.80", ec="0.35", hatch="///",
                                    label=f"stable ({len(m.pockets)} pocket"
                                          f"{'s' if len(m.pockets) != 1 else ''}, "
                                          f"area {m.stable_area:.4g} s$^2$)"))
            ax.legend(loc="upper right", fontsize=7, framealpha=0.9)
        if title:
            ax.set_title(title, fontsize=9)
        if own:
            save(fig, path)
    return path
