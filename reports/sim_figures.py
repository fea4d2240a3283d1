"""Figures of the digital twin's runs (the paper's Figs. 5, 6 and 9), drawn from results.

Each function takes twin results (objects with ``t``, ``state``, ``reference``, ``response``,
``delays``, ``disturbance``, ``verdict``: :class:`design.twin.Simulation`) and draws them; unit
changes for reading (m to cm, rad to degrees) are the only arithmetic. Lines are told apart by
style and grey level, so the figures survive greyscale printing.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib as mpl
from matplotlib.figure import Figure

from .figures import STYLE, save  # noqa: E402

__all__ = [
    "tracking_figure",
    "disturbance_figure",
    "section_v_figures",
    "twin_axes",
    "twin_figure",
    "twin_plot",
]

_DEG = 180.0 / math.pi
_STYLES = [
    dict(color="0.0", ls="-"),
    dict(color="0.45", ls="--"),
    dict(color="0.2", ls="-."),
    dict(color="0.6", ls=":"),
    dict(color="0.3", ls=(0, (5, 1, 1, 1))),
]


def _delay_label(res) -> str:
    """The realised delays: in ms for a problem in seconds, else in its own time unit."""
    unit = getattr(res, "time_unit", "s")
    if unit == "s":
        return "(" + ", ".join(f"{t * 1e3:g}" for t in res.delays.realised) + ") ms"
    return "(" + ", ".join(f"{t:.4g}" for t in res.delays.realised) + f") {unit}"


def _states_label(what: str, result, states) -> str:
    """``what`` with the selected states' units: ``T (K), c_A (mol/L)``, one unit when they
    share it, ``what`` alone when the plant states none."""
    units = dict(zip(result.state_names, getattr(result, "state_units", ()) or ()))
    us = [units.get(n, "") for n in states]
    if not any(us):
        return what
    if len(set(us)) == 1:
        return f"{what} ({us[0]})"
    return f"{what}: " + ", ".join(f"{n} ({u})" if u else n for n, u in zip(states, us))


def tracking_figure(results, path, labels=None, title: str = ""):
    """Tracking plots: x and x_d (cm), theta and theta_d (degrees) against time, one column per
    result (e.g. case I and case II at P1, as the paper's Figs. 5 and 6)."""
    results = list(results)
    labels = list(labels) if labels is not None else [r.problem for r in results]
    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(4.2 * len(results), 5.0))
        axs = fig.subplots(2, len(results), squeeze=False, sharex="col")
        for j, (res, lab) in enumerate(zip(results, labels)):
            ax_x, ax_t = axs[0, j], axs[1, j]
            ax_x.plot(
                res.t,
                res.reference[:, 0] * 100,
                color="0.55",
                ls="--",
                lw=1.4,
                label=r"desired $x_d$",
            )
            ax_x.plot(res.t, res.state[:, 0] * 100, color="0.0", ls="-", lw=0.9, label=r"cart $x$")
            ax_t.plot(
                res.t,
                res.reference[:, 1] * _DEG,
                color="0.55",
                ls="--",
                lw=1.4,
                label=r"desired $\theta_d$",
            )
            ax_t.plot(
                res.t,
                res.state[:, 1] * _DEG,
                color="0.0",
                ls="-",
                lw=0.9,
                label=r"pendulum $\theta$",
            )
            ax_x.set_title(
                f"{lab}\n"
                + r"$(\tau_1, \tau_2)$ = "
                + _delay_label(res)
                + ("" if not res.diverged else f"\n{res.verdict}"),
                fontsize=8,
            )
            ax_x.set_ylabel("cart position x (cm)")
            ax_t.set_ylabel(r"pendulum angle $\theta$ (deg)")
            ax_t.set_xlabel("time t (s)")
            for ax in (ax_x, ax_t):
                ax.legend(loc="upper right", fontsize=7, framealpha=0.9)
        if title:
            fig.suptitle(title, fontsize=9)
        save(fig, path)
    return path


def disturbance_figure(results, path, labels=None, title: str = "", which: str = "response"):
    """Disturbance plots, x in mm and theta in degrees, one line per result (the paper's Fig. 9).

    ``which="response"`` draws the tracking errors caused by the impulse (disturbed run minus
    the undisturbed one); ``which="error"`` the raw tracking errors of the disturbed run, as
    the rig would record them.
    """
    if which not in ("response", "error"):
        raise ValueError(f"which must be 'response' or 'error', not {which!r}")
    results = list(results)
    labels = list(labels) if labels is not None else [r.problem for r in results]
    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(6.8, 5.6))
        (ax_x, ax_t) = fig.subplots(2, 1, sharex=True)
        for k, (res, lab) in enumerate(zip(results, labels)):
            if res.response is None:
                raise ValueError(
                    f"result {lab!r} has no impulse response (scenario {res.scenario!r})"
                )
            st = _STYLES[k % len(_STYLES)]
            extra = ""
            d = res.disturbance
            if d is not None and d.decay_rate is not None:
                extra = f", envelope decay {d.decay_rate:.3g} 1/s"
            elif res.diverged:
                extra = ", diverged"
            name = f"{lab} {_delay_label(res)}{extra}"
            series = res.response if which == "response" else res.error
            ax_x.plot(res.t, series[:, 0] * 1e3, lw=0.9, label=name, **st)
            ax_t.plot(res.t, series[:, 1] * _DEG, lw=0.9, label=name, **st)
        if results and results[0].impulse is not None:
            t0 = results[0].impulse.time
            for ax in (ax_x, ax_t):
                ax.axvline(t0, color="0.7", lw=0.8, ls=":")
            ax_x.annotate(
                "impulse",
                (t0, 0),
                xytext=(4, 4),
                textcoords="offset points",
                fontsize=7,
                color="0.4",
            )
        ax_x.set_ylabel(r"cart error $x_d - x$ (mm)")
        ax_t.set_ylabel(r"angle error $\theta_d - \theta$ (deg)")
        ax_x.set_title(
            "tracking errors caused by the impulse (disturbed minus undisturbed run)"
            if which == "response"
            else "tracking errors of the disturbed run",
            fontsize=8,
        )
        ax_t.set_xlabel("time t (s)")
        ax_x.legend(loc="lower right", fontsize=7, framealpha=0.9)
        if title:
            fig.suptitle(title, fontsize=9)
        save(fig, path)
    return path


def section_v_figures(runs, out_dir) -> dict:
    """The tracking figure (both cases at P1) and the disturbance figure (P3, P4 of case II) of
    a :class:`design.twin.SectionV`, as PNG files in ``out_dir``; returns {name: path}."""
    out = Path(out_dir)
    paths = {"tracking": out / "twin_tracking_P1.png", "disturbance": out / "twin_disturbance.png"}
    tracking_figure(
        list(runs.tracking.values()),
        paths["tracking"],
        labels=list(runs.tracking.keys()),
        title="Digital twin: trajectory tracking (paper's Figs. 5 and 6)",
    )
    disturbance_figure(
        list(runs.disturbance.values()),
        paths["disturbance"],
        labels=[f"case II {k}" for k in runs.disturbance],
        title="Digital twin: impulsive torque on the cart motor (paper's Fig. 9)",
    )
    return paths


def twin_axes(result, ax, which: str = "tracking", states=None):
    """Draw one run of a twin into the given Axes and return it.

    Works for any result with ``t``, ``state``, ``reference``, ``error``, ``response``,
    ``state_names`` and ``tracked`` (a :class:`design.twin.Simulation` of either twin).
    ``which``: ``"tracking"`` draws each selected state and its reference, ``"error"`` the
    tracking errors ``X_d - X``, ``"response"`` the response to the impulse (disturbed minus
    undisturbed run, with the fitted decay rate in the legend). ``states``: names to draw
    (default: the referenced states for tracking and error, every state for the response).
    Values are in the plant's own units; the axes say them where the result has them
    (``time_unit``, ``state_units``; seconds and no state units otherwise).
    """
    unit = getattr(result, "time_unit", "s")
    if which not in ("tracking", "error", "response"):
        raise ValueError(f"which must be 'tracking', 'error' or 'response', not {which!r}")
    names = list(result.state_names)
    if states is None:
        refd = list(getattr(result, "tracked", ()) or ())
        states = refd if (which != "response" and refd) else names
    unknown = [s for s in states if s not in names]
    if unknown:
        raise ValueError(f"no state named {unknown[0]!r}; states: {', '.join(names)}")
    if which == "response" and result.response is None:
        raise ValueError("the result has no impulse response (tracking scenario)")
    for k, name in enumerate(states):
        i = names.index(name)
        st = _STYLES[k % len(_STYLES)]
        if which == "tracking":
            ax.plot(
                result.t,
                result.reference[:, i],
                lw=1.4,
                color="0.6",
                ls="--",
                label=f"{name} desired",
            )
            ax.plot(result.t, result.state[:, i], lw=0.9, color=st["color"], ls="-", label=name)
        else:
            series = result.error if which == "error" else result.response
            lab = name
            d = getattr(result, "disturbance", None)
            rate = d.rate_of(name) if which == "response" and d is not None else None
            if rate is not None:
                lab += f" (decay {rate:.3g} 1/{unit})"
            ax.plot(result.t, series[:, i], lw=0.9, label=lab, **st)
    if which == "response" and getattr(result, "impulse", None) is not None:
        ax.axvline(result.impulse.time, color="0.7", lw=0.8, ls=":")
    ax.set_xlabel(f"time t ({unit})")
    what = {
        "tracking": "state",
        "error": r"tracking error $X_d - X$",
        "response": "response to the impulse",
    }[which]
    ax.set_ylabel(_states_label(what, result, states))
    ax.legend(loc="upper right", fontsize=7, framealpha=0.9)
    return ax


def _title(result, title: str = "") -> str:
    return (
        (title or result.problem)
        + "\n"
        + "delays "
        + _delay_label(result)
        + ("" if not result.diverged else f"; {result.verdict}")
    )


def twin_plot(result, ax=None, which: str = "tracking", states=None):
    """One panel of a run (:func:`twin_axes`): drawn into ``ax`` and ``ax`` returned, or, when
    ``ax`` is None, into a new :class:`matplotlib.figure.Figure` (titled with the problem and
    the delays), which is returned. No file is written; ``fig.savefig`` writes one."""
    if ax is not None:
        return twin_axes(result, ax, which, states)
    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(6.8, 3.4))
        ax = fig.subplots()
        twin_axes(result, ax, which, states)
        ax.set_title(_title(result), fontsize=8)
        fig.tight_layout()
    return fig


def twin_figure(result, path, title: str = ""):
    """A run of either twin as a PNG/SVG file: tracking and errors (tracking scenario), or
    the impulse response (impulse scenario); returns ``path``."""
    with mpl.rc_context(STYLE):
        fig = Figure(figsize=(6.8, 5.6))
        axs = fig.subplots(2, 1, sharex=True)
        twin_axes(result, axs[0], "tracking")
        twin_axes(result, axs[1], "response" if result.response is not None else "error")
        axs[0].set_title(_title(result, title), fontsize=8)
        save(fig, path)
    return path
