"""The figure of a transitions scan (:func:`design.studies.transitions.transitions`).

Two panels share the varied parameter as x axis: the stable-pocket areas (s^2; the pocket of the
inherent delays, the upper pocket, and all pockets together) and the certified Re s_dom at the
scanned named points (1/s). Refined transitions are vertical dashed lines, labelled; the
problem's own value is a dash-dot line; values where the map was inconclusive are marked at the
foot of the area panel. Greyscale-readable; nothing here computes a number not in the result.
"""

from __future__ import annotations

import matplotlib as mpl
from matplotlib.figure import Figure

from .figures import STYLE, save
from .labels import parameter_label

__all__ = ["transitions_figure"]


def transitions_figure(result, path, title: str = "", marks=None):
    """Draw a transitions scan.

    Parameters
    ----------
    result : dict
        :func:`design.studies.transitions.transitions` (or its JSON).
    path : str or pathlib.Path
        PNG or SVG file (written atomically).
    title : str, optional
    marks : dict, optional
        Extra labelled values of the parameter drawn as dotted lines (e.g. a reading's value).

    Returns
    -------
    path
    """
    rows = list(result["rows"]) + list(result.get("extended") or [])
    if not rows:
        raise ValueError("the transitions result has no rows to draw")
    ok = [r for r in rows if r["status"] == "mapped"]
    bad = [r for r in rows if r["status"] != "mapped"]
    x = [r["value"] for r in ok]
    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(6.4, 6.0))
        ax_a, ax_r = fig.subplots(2, 1, sharex=True)
        ax_a.plot(
            x,
            [r["stable_area"] for r in ok],
            color="0.0",
            lw=1.2,
            marker="o",
            ms=3,
            label="all pockets",
        )
        ax_a.plot(
            x,
            [r["inherent_pocket_area"] for r in ok],
            color="0.35",
            lw=1.0,
            ls="--",
            marker="s",
            ms=3,
            mfc="1.0",
            label="pocket of the inherent delays",
        )
        ax_a.plot(
            x,
            [r["upper_area"] for r in ok],
            color="0.55",
            lw=1.0,
            ls="-.",
            marker="^",
            ms=3,
            label="upper pocket (apart from it, tau2 in "
            f"{result['upper_band'][0]:g}-{result['upper_band'][1]:g} s)",
        )
        if bad:
            ax_a.plot(
                [r["value"] for r in bad],
                [0.05] * len(bad),
                ls="none",
                marker="D",
                ms=5,
                mfc="1.0",
                mec="0.3",
                transform=ax_a.get_xaxis_transform(),
                label="map inconclusive (two counting paths disagree)",
            )
        dashes = ["-", "--", "-.", ":"]
        for k, nm in enumerate(result["points"]):
            ys = [(r["value"], r["points"][nm]["re_sdom"]) for r in ok if nm in r["points"]]
            ax_r.plot(
                *zip(*ys),
                color=f"{0.2 * (k % 4):.2f}",
                ls=dashes[k % 4],
                lw=1.1,
                marker=".",
                ms=4,
                label=f"{nm} (certified)",
            )
        ax_r.axhline(0.0, color="0.0", lw=0.8, ls=":")
        for t in result["transitions"]:
            at = t["at"] if t["at"] is not None else 0.5 * (t["lo"] + t["hi"])
            for ax in (ax_a, ax_r):
                ax.axvline(at, color="0.45", lw=0.8, ls="--", zorder=0)
            ax_r.text(
                at,
                0.98,
                f" {_short(t)} ({at:.4g})",
                rotation=90,
                va="top",
                ha="right",
                fontsize=6,
                transform=ax_r.get_xaxis_transform(),
            )
        cur = result["current"]
        end = result["values"][-1]
        for ax in (ax_a, ax_r):
            ax.axvline(cur, color="0.2", lw=1.0, ls="-.", zorder=0)
            if result.get("extended"):
                ax.axvspan(end, result["extended"][-1]["value"], color="0.92", zorder=-1)
        if result.get("extended"):
            ax_a.fill_between([], [], color="0.92", label="past the scanned range")
        ax_a.plot([], [], color="0.2", lw=1.0, ls="-.", label=f"as printed ({cur:.4g})")
        for name, v in (marks or {}).items():
            for ax in (ax_a, ax_r):
                ax.axvline(v, color="0.2", lw=1.0, ls=":", zorder=0)
            ax_a.plot([], [], color="0.2", lw=1.0, ls=":", label=f"{name} ({v:.4g})")
        ax_a.set_ylabel("stable-pocket area (s$^2$)")
        ax_r.set_ylabel(r"Re $s_\mathrm{dom}$ (1/s)")
        ax_r.set_xlabel(parameter_label(result["kind"], result["entry"]))
        ax_a.legend(loc="best", fontsize=6, framealpha=0.9)
        ax_r.legend(loc="lower right", fontsize=6, framealpha=0.9)
        if title:
            ax_a.set_title(title, fontsize=9)
        fig.align_ylabels((ax_a, ax_r))
        save(fig, path)
    return path


def _short(t) -> str:
    """A transition's label on the figure: 'P5 unstable', 'upper pocket splits off', ..."""
    if t.get("point"):
        return t["what"].replace(" turns ", " ")
    return {
        ("merged", "separate"): "upper pocket splits off",
        ("separate", "merged"): "upper pocket joins",
        ("separate", "absent"): "upper pocket gone",
        ("absent", "separate"): "upper pocket appears",
    }.get((t.get("from"), t.get("to")), t["what"])
