"""Text for the figures: delay and parameter names as axis labels, labels that do not overlap.

:func:`place_labels` puts each label at the first of a ring of candidate offsets around its
point whose box (estimated from the font size and the text length, in display pixels) overlaps
neither an earlier label, nor a marked point, nor the given boxes to avoid, nor the axes'
edge; if every candidate collides, the one with the smallest overlap is used. Greedy, so the
result depends on the order of the points, but it never stacks two labels on each other when
there is room.

Every label with a unit takes the problem's :class:`~problems.units.Units` (``units``; None
is seconds, the default of every problem): delays are in its time unit, areas of the delay
plane in its square, Re s in its inverse (:func:`delay_label`, :func:`area_label`,
:func:`re_label`, :func:`time_label`).
"""

from __future__ import annotations

import re

import numpy as np

from problems.units import SECONDS, Units

__all__ = [
    "area_label",
    "as_units",
    "delay_label",
    "parameter_label",
    "place_labels",
    "re_label",
    "region_labels",
    "time_label",
]

# Candidate offsets (points) of a label's lower-left corner from its point, in preference order,
# as functions of the label's width and height.
_OFFSETS = (
    lambda w, h: (4, 3),
    lambda w, h: (4, -h - 3),
    lambda w, h: (-w - 4, 3),
    lambda w, h: (-w - 4, -h - 3),
    lambda w, h: (-w / 2, 6),
    lambda w, h: (-w / 2, -h - 6),
    lambda w, h: (8, 12),
    lambda w, h: (-w - 8, 12),
    lambda w, h: (8, -h - 12),
    lambda w, h: (-w - 8, -h - 12),
    lambda w, h: (14, -4),
    lambda w, h: (-w - 14, -4),
)


def as_units(units) -> Units:
    """The :class:`~problems.units.Units` of ``units``: a ``Units``, its plain data
    (``{"time": "min", ...}``, what a report's problem section holds) or None (seconds)."""
    if units is None:
        return SECONDS
    if isinstance(units, Units):
        return units
    return Units.from_dict(units)


def delay_label(name: str, units=None) -> str:
    """An axis label for a delay in the problem's time unit: ``tau1`` as $\\tau_1$ (s),
    ``tau_pump1`` as $\\tau_{pump1}$ (s)."""
    t = as_units(units).time
    m = re.fullmatch(r"tau_?(\w*)", str(name))
    if m:
        sub = m.group(1)
        return (rf"$\tau_{{{sub}}}$" if sub else r"$\tau$") + f" ({t})"
    return f"{name} ({t})"


def re_label(units=None, what: str = "") -> str:
    """The label of Re s_dom in the inverse of the time unit, ``Re $s_dom$ <what> (1/min)``."""
    return r"Re $s_\mathrm{dom}$" + (f" {what}" if what else "") + f" ({as_units(units).rate})"


def area_label(units=None, what: str = "stable-pocket area") -> str:
    """The label of an area of the delay plane, ``<what> (min$^2$)``."""
    return f"{what} ({as_units(units).area_tex})"


def time_label(units=None) -> str:
    """The label of a time axis, ``time t (min)``."""
    return f"time t ({as_units(units).time})"


def parameter_label(kind: str, entry) -> str:
    """The axis label of a varied parameter of a what-if or transitions study.

    ``kind`` and ``entry`` as in the study's result: ``"alpha"`` (the gain scale),
    ``"parameter"`` (a physical parameter, ``entry`` its name), ``"plant_A"`` / ``"plant_B"``
    (an entry of a plant matrix, ``entry`` = (row, column)), otherwise an entry of K.
    """
    if kind == "alpha":
        return r"gain scale $\alpha$ ($K' = \alpha K_0$, dimensionless)"
    if kind == "parameter":
        return f"plant parameter {entry} (the gain held)"
    if kind in ("plant_A", "plant_B"):
        i, j = entry
        return f"plant entry {kind[-1]}[{i},{j}] (0-based; the gain held)"
    i, j = entry
    return rf"gain entry $K_{{{i},{j}}}$ (0-based; input units per state units)"


def _overlap(a, b) -> float:
    dx = min(a[2], b[2]) - max(a[0], b[0])
    dy = min(a[3], b[3]) - max(a[1], b[1])
    return dx * dy if dx > 0 and dy > 0 else 0.0


def place_labels(ax, points: dict, fontsize: float = 8, avoid=(), boxed: bool = False) -> list:
    """Annotate ``{text: (x, y)}`` in data coordinates without overlaps; the boxes used."""
    if not points:
        return list(avoid)
    fig = ax.figure
    px = fig.dpi / 72.0
    trans = ax.transData
    frame = ax.bbox.extents if fig.get_figwidth() else None
    xy = {k: trans.transform(v) for k, v in points.items()}
    taken = list(avoid)
    r = 3.0 * px  # the marker, as a small box
    taken += [(p[0] - r, p[1] - r, p[0] + r, p[1] + r) for p in xy.values()]
    for text, (x, y) in points.items():
        X, Y = xy[text]
        w = 0.62 * fontsize * max(len(str(text)), 1)
        h = 1.15 * fontsize
        best, best_cost = None, np.inf
        for off in _OFFSETS:
            dx, dy = off(w, h)
            box = (X + dx * px, Y + dy * px, X + (dx + w) * px, Y + (dy + h) * px)
            cost = sum(
                _overlap(box, t)
                for t in taken
                if not (t[0] <= X <= t[2] and t[1] <= Y <= t[3] and t[2] - t[0] <= 2 * r + 1e-9)
            )
            if frame is not None and (
                box[0] < frame[0] or box[2] > frame[2] or box[1] < frame[1] or box[3] > frame[3]
            ):
                cost += 0.5 * w * h * px * px
            if cost < best_cost:
                best, best_cost = ((dx, dy), box), cost
            if cost == 0:
                break
        (dx, dy), box = best
        kw = (
            {"bbox": {"boxstyle": "round,pad=0.1", "fc": "w", "ec": "none", "alpha": 0.7}}
            if boxed
            else {}
        )
        ax.annotate(
            str(text),
            (x, y),
            xytext=(dx, dy),
            textcoords="offset points",
            fontsize=fontsize,
            ha="left",
            va="bottom",
            **kw,
        )
        taken.append(box)
    return taken


def region_labels(
    ax,
    regions,
    box_area: float,
    fontsize: float = 6.5,
    min_fraction: float = 0.004,
    limit: int = 60,
) -> list:
    """Label unstable regions (``Region`` objects) with their unstable-root count.

    Regions smaller than ``min_fraction`` of the box are left unlabelled (the label would cover
    them); at most ``limit`` labels, the largest regions first. Returns the label boxes.
    """
    fig = ax.figure
    px = fig.dpi / 72.0
    boxes = []
    big = sorted(
        (r for r in regions if r.unstable_roots > 0 and r.area >= min_fraction * box_area),
        key=lambda r: -r.area,
    )[:limit]
    for rg in big:
        text = str(int(rg.unstable_roots))
        X, Y = ax.transData.transform(rg.point)
        w, h = 0.62 * fontsize * len(text) + 4, 1.2 * fontsize + 2
        box = (X - w * px / 2, Y - h * px / 2, X + w * px / 2, Y + h * px / 2)
        if any(_overlap(box, b) for b in boxes):
            continue
        ax.text(
            *rg.point,
            text,
            ha="center",
            va="center",
            fontsize=fontsize,
            color="0.15",
            bbox={"boxstyle": "square,pad=0.15", "fc": "w", "ec": "0.5", "lw": 0.4},
        )
        boxes.append(box)
    return boxes
