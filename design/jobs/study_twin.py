"""The simulation section of a report: twin runs at the scheduled point of any problem.

The cart-pendulum runs on its nonlinear twin (:mod:`design.twin.cart_pendulum`); every other
feedback-form plant on the sampled-data linear twin (:mod:`design.twin.linear`). Each entry is
plain data for the report: the scenario, the realised delays, the figures and the metrics.
:func:`twin_entry` and the cart-pendulum's metrics also build the main job's entries of the
paper's section V (:mod:`design.jobs.paper.job`).
"""

from __future__ import annotations

import numpy as np

from design.twin.cart_pendulum import simulate
from design.twin.linear import simulate_linear
from design.twin.linear_settings import linear_settings_from_problem

__all__ = [
    "simulation_stage",
    "linear_simulations",
    "twin_entry",
    "cart_tracking_metrics",
    "cart_impulse_metrics",
]

#: The name of the -Re s_dom metric beside a measured decay rate.
ROOT_METRIC = "-Re s_dom at the point (rightmost root)"


def twin_entry(
    kind: str,
    title: str,
    run,
    figures: list,
    metrics: list,
    *,
    case="problem",
    point=None,
    notes=None,
) -> dict:
    """The report's entry of one twin run: scenario, (named point,) case, realised delays,
    figures, metrics and notes (default: the run's verdict)."""
    d = {"kind": kind, "title": title}
    if point is not None:
        d["point"] = point
    d.update(
        {
            "case": case,
            "tau": list(run.delays.realised),
            "figures": figures,
            "metrics": metrics,
            "notes": [run.verdict] if notes is None else notes,
        }
    )
    return d


def cart_tracking_metrics(tm, peaks: bool = False) -> list:
    """The cart-pendulum's tracking metrics: RMS (and with ``peaks`` peak) errors of the cart in
    mm and of the angle in degrees; [] without tracking metrics."""
    if tm is None:
        return []
    rows = [("RMS x error", tm.rms_x * 1e3, "mm")]
    if peaks:
        rows.append(("peak x error", tm.peak_x * 1e3, "mm"))
    rows.append(("RMS theta error", float(np.degrees(tm.rms_theta)), "deg"))
    if peaks:
        rows.append(("peak theta error", float(np.degrees(tm.peak_theta)), "deg"))
    return [{"name": n, "value": v, "unit": u} for n, v, u in rows]


def cart_impulse_metrics(dm, re_sdom: float, root_name: str = ROOT_METRIC, settling=False) -> list:
    """The cart-pendulum's impulse metrics: the decay rate of the error envelope beside -Re s_dom
    at the point (named ``root_name``), and with ``settling`` the settling time; [] without
    disturbance metrics."""
    if dm is None:
        return []
    out = [
        {"name": "decay rate of the error envelope", "value": dm.decay_rate, "unit": "1/s"},
        {"name": root_name, "value": -re_sdom, "unit": "1/s"},
    ]
    if settling:
        out.append({"name": "settling time", "value": dm.settling_time, "unit": "s"})
    return out


def simulation_stage(p, s, fig_dir, figures):
    """Twin runs at the scheduled point: (entries, skip reason). The cart-pendulum runs on its
    nonlinear twin; every other feedback-form plant on the sampled-data linear twin."""
    if s is None or not s.feasible:
        return [], "no scheduled point to simulate at"
    if p.model != "cart_pendulum":
        return linear_simulations(p, s, fig_dir, figures), ""
    # reports.sim_figures imports matplotlib: loaded when the first figure is drawn
    from reports.sim_figures import disturbance_figure, tracking_figure

    tr = simulate(p, s.tau, "tracking", 10.0)
    tracking_figure([tr], fig_dir / "tracking.png", labels=[p.title])
    figures["tracking.png"] = fig_dir / "tracking.png"
    im = simulate(p, s.tau, "impulse", 20.0)
    disturbance_figure([im], fig_dir / "impulse.png", labels=[p.title])
    figures["impulse.png"] = fig_dir / "impulse.png"
    out = [
        twin_entry(
            "tracking",
            "Tracking at the scheduled point",
            tr,
            ["tracking.png"],
            cart_tracking_metrics(tr.tracking),
        ),
        twin_entry(
            "disturbance",
            "Impulse at the scheduled point",
            im,
            ["impulse.png"],
            cart_impulse_metrics(im.disturbance, s.re_sdom, "-Re s_dom at the point"),
        ),
    ]
    return out, ""


def linear_simulations(p, s, fig_dir, figures) -> list:
    """Tracking (when the problem names a reference) and an input impulse on the linear twin."""
    # reports.sim_figures imports matplotlib: loaded when the first figure is drawn
    from reports.sim_figures import twin_figure

    _, duration, _, ref = linear_settings_from_problem(p)
    out = []
    if getattr(ref, "names", ()):
        tr = simulate_linear(p, s.tau, "tracking", duration)
        twin_figure(tr, fig_dir / "tracking.png", title=f"Tracking, {p.title}")
        figures["tracking.png"] = fig_dir / "tracking.png"
        tm = tr.tracking
        metrics = (
            []
            if tm is None
            else [{"name": f"RMS {n} error", "value": tm.rms[n], "unit": ""} for n in ref.names]
        )
        out.append(
            twin_entry(
                "tracking",
                "Tracking at the scheduled point (linear twin)",
                tr,
                ["tracking.png"],
                metrics,
                notes=[tr.verdict, tr.feedforward_note],
            )
        )
    im = simulate_linear(p, s.tau, "impulse", duration)
    twin_figure(im, fig_dir / "impulse.png", title=f"Impulse, {p.title}")
    figures["impulse.png"] = fig_dir / "impulse.png"
    dm = im.disturbance
    metrics = [{"name": ROOT_METRIC, "value": -s.re_sdom, "unit": "1/s"}]
    if dm is not None and dm.decay_rate is not None:
        metrics.insert(
            0, {"name": "decay rate of the impulse response", "value": dm.decay_rate, "unit": "1/s"}
        )
    if dm is not None and dm.settling_time is not None:
        metrics.append({"name": "settling time", "value": dm.settling_time, "unit": "s"})
    notes = [im.verdict]
    if dm is not None and dm.decay_rate is None:
        notes.append(
            "no decay rate: the response did not fit one exponential envelope (noise or "
            "quantisation)"
        )
    out.append(
        twin_entry(
            "disturbance",
            "Input impulse at the scheduled point (linear twin)",
            im,
            ["impulse.png"],
            metrics,
            notes=notes,
        )
    )
    return out
