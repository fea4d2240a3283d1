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

__all__ = ["stability_map_figure", "dominant_map_figure", "save"]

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
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)          # mkstemp makes 0600; publish as a normal file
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


def dominant_map_figure(tau1, tau2, real, path, title: str = "", points: dict | None = None,
                        levels: int = 12, ax=None):
    """The rightmost root's real part over the delay plane (the paper's Figs. 7 and 8).

    Parameters
    ----------
    tau1, tau2 : 1-D arrays (s), the grid, increasing.
    real : 2-D array, ``real[j, i]`` = Re s_dom (1/s) at ``(tau1[i], tau2[j])``; NaN where
        no root was computed (drawn blank).
    path : PNG or SVG file to write (ignored when ``ax`` is given).
    points : optional ``{name: (tau1, tau2)}`` to mark.

    Filled contours in 'cividis' (lightness rises monotonically, so the map reads in
    greyscale), labelled contour lines, and the stability boundary Re s_dom = 0 drawn thick.
    """
    t1 = np.asarray(tau1, dtype=float)
    t2 = np.asarray(tau2, dtype=float)
    z = np.asarray(real, dtype=float)
    if t1.ndim != 1 or t2.ndim != 1 or t1.size < 2 or t2.size < 2:
        raise ValueError(f"tau1 and tau2 must be 1-D grids of at least 2 values, got shapes "
                         f"{t1.shape} and {t2.shape}")
    if z.shape != (t2.size, t1.size):
        raise ValueError(f"real must have shape (len(tau2), len(tau1)) = {(t2.size, t1.size)}, "
                         f"got {z.shape}")
    if not np.isfinite(z).any():
        raise ValueError("real has no finite value to draw")
    with plt.rc_context(STYLE):
        own = ax is None
        if own:
            fig, ax = plt.subplots(figsize=(6.2, 4.6))
        else:
            fig = ax.figure
        zm = np.ma.masked_invalid(z)
        cs = ax.contourf(t1, t2, zm, levels=levels, cmap="cividis")
        lines = ax.contour(t1, t2, zm, levels=cs.levels, colors="k", linewidths=0.3, alpha=0.6)
        ax.clabel(lines, lines.levels[::2], fontsize=6, fmt="%.2g")
        zmin, zmax = float(np.nanmin(z)), float(np.nanmax(z))
        if zmin < 0.0 < zmax:
            ax.contour(t1, t2, zm, levels=[0.0], colors="k", linewidths=1.6)
        ax.plot([], [], "k-", lw=1.6, label=r"Re $s_\mathrm{dom}$ = 0 (stability boundary)")
        cb = fig.colorbar(cs, ax=ax)
        cb.set_label(r"Re $s_\mathrm{dom}$ (1/s)")
        if points:
            first = True
            for name, (p1, p2) in points.items():
                if t1[0] <= p1 <= t1[-1] and t2[0] <= p2 <= t2[-1]:
                    ax.plot(p1, p2, "o", ms=4, mfc="w", mec="k", mew=1.0,
                            label="named point" if first else None)
                    first = False
                    ax.annotate(name, (p1, p2), xytext=(4, 3), textcoords="offset points",
                                fontsize=8, color="k",
                                bbox=dict(boxstyle="round,pad=0.1", fc="w", ec="none", alpha=0.7))
        ax.set_xlim(t1[0], t1[-1])
        ax.set_ylim(t2[0], t2[-1])
        ax.set_xlabel(r"$\tau_1$ (s)")
        ax.set_ylabel(r"$\tau_2$ (s)")
        ax.legend(loc="upper right", fontsize=7, framealpha=0.9)
        if title:
            ax.set_title(title, fontsize=9)
        if own:
            save(fig, path)
    return path


def alpha_scan_figure(alphas, areas, pockets, feasible, path, chosen=None, paper=None,
                      title: str = ""):
    """Stable-pocket area and pocket count against alpha (K' = alpha K), feasibility marked."""
    alphas, areas = np.asarray(alphas, float), np.asarray(areas, float)
    pockets, feasible = np.asarray(pockets, int), np.asarray(feasible, bool)
    order = np.argsort(alphas)
    alphas, areas, pockets, feasible = alphas[order], areas[order], pockets[order], feasible[order]
    with plt.rc_context(STYLE):
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.2, 4.4), sharex=True,
                                     gridspec_kw={"height_ratios": [2, 1]})
        a1.semilogy(alphas, areas, "-", color="0.5", lw=0.8)
        a1.semilogy(alphas[feasible], areas[feasible], "o", mfc="k", mec="k", ms=4,
                    label="meets the constraints")
        a1.semilogy(alphas[~feasible], areas[~feasible], "x", color="k", ms=5,
                    label="violates a constraint")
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
        a1.set_ylabel("stable area (s$^2$)")
        a2.set_ylabel("pockets")
        a2.set_xlabel(r"gain scale $\alpha$ (K' = $\alpha$ K)")
        a2.yaxis.get_major_locator().set_params(integer=True)
        a1.legend(fontsize=7, loc="upper right")
        if title:
            a1.set_title(title, fontsize=9)
        save(fig, path)
    return path


def schedule_figure(m, moves, path, title: str = "", points: dict | None = None):
    """The map with each scheduling move drawn as an arrow, inherent -> scheduled point.

    ``moves``: list of dicts with "inherent", "scheduled", "label" and "margin" (s, half-width
    of the jitter square drawn around the scheduled point).
    """
    from matplotlib.patches import Rectangle
    with plt.rc_context(STYLE):
        fig, ax = plt.subplots(figsize=(6.2, 4.6))
        stability_map_figure(m, None, title=title, points=points, ax=ax)
        for mv in moves:
            (x0, y0), (x1, y1) = mv["inherent"], mv["scheduled"]
            ax.annotate("", xy=(x1, y1), xytext=(x0, y0),
                        arrowprops=dict(arrowstyle="->", color="k", lw=1.2))
            ax.plot(x0, y0, "s", ms=4, mfc="k", mec="k")
            ax.plot(x1, y1, "D", ms=4, mfc="w", mec="k")
            h = mv.get("margin", 0.0)
            if h:
                ax.add_patch(Rectangle((x1 - h, y1 - h), 2 * h, 2 * h, fill=False, lw=0.6,
                                       ec="k"))
            ax.annotate(mv.get("label", ""), (x1, y1), xytext=(5, -10),
                        textcoords="offset points", fontsize=7)
        ax.plot([], [], "s", ms=4, mfc="k", mec="k", label="inherent delays")
        ax.plot([], [], "D", ms=4, mfc="w", mec="k", label="scheduled delays")
        ax.legend(loc="upper right", fontsize=7, framealpha=0.9)
        save(fig, path)
    return path
