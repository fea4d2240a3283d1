"""The study's simulation section: twin runs at the scheduled point of any problem.

The cart-pendulum runs on its nonlinear twin (:mod:`design.twin.cart_pendulum`); every other
feedback-form plant on the sampled-data linear twin (:mod:`design.twin.linear`). Each entry is
plain data for the report: the scenario, the realised delays, the figures and the metrics.
"""

from __future__ import annotations

import numpy as np

__all__ = ["simulation_stage", "linear_simulations"]


def simulation_stage(p, s, fig_dir, figures):
    """Twin runs at the scheduled point: (entries, skip reason). The cart-pendulum runs on its
    nonlinear twin; every other feedback-form plant on the sampled-data linear twin."""
    if s is None or not s.feasible:
        return [], "no scheduled point to simulate at"
    if p.model != "cart_pendulum":
        return linear_simulations(p, s, fig_dir, figures), ""
    from design.twin.cart_pendulum import simulate
    from reports.sim_figures import disturbance_figure, tracking_figure

    tr = simulate(p, s.tau, "tracking", 10.0)
    tracking_figure([tr], fig_dir / "tracking.png", labels=[p.title])
    figures["tracking.png"] = fig_dir / "tracking.png"
    tm = tr.tracking
    track_metrics = (
        []
        if tm is None
        else [
            {"name": "RMS x error", "value": tm.rms_x * 1e3, "unit": "mm"},
            {"name": "RMS theta error", "value": float(np.degrees(tm.rms_theta)), "unit": "deg"},
        ]
    )
    im = simulate(p, s.tau, "impulse", 20.0)
    disturbance_figure([im], fig_dir / "impulse.png", labels=[p.title])
    figures["impulse.png"] = fig_dir / "impulse.png"
    dm = im.disturbance
    impulse_metrics = (
        []
        if dm is None
        else [
            {"name": "decay rate of the error envelope", "value": dm.decay_rate, "unit": "1/s"},
            {"name": "-Re s_dom at the point", "value": -s.re_sdom, "unit": "1/s"},
        ]
    )
    out = [
        _entry("tracking", "Tracking at the scheduled point", tr, "tracking.png", track_metrics),
        _entry("disturbance", "Impulse at the scheduled point", im, "impulse.png", impulse_metrics),
    ]
    return out, ""


def linear_simulations(p, s, fig_dir, figures) -> list:
    """Tracking (when the problem names a reference) and an input impulse on the linear twin."""
    from design.twin.linear import simulate_linear
    from design.twin.linear_settings import linear_settings_from_problem
    from reports.sim_figures import twin_figure

    _, duration, _, ref = linear_settings_from_problem(p)
    out = []
    if getattr(ref, "names", ()):
        tr = simulate_linear(p, s.tau, "tracking", duration)
        twin_figure(tr, fig_dir / "tracking.png", title=f"Tracking, {p.title}")
        figures["tracking.png"] = fig_dir / "tracking.png"
        tm = tr.tracking
        out.append(
            {
                "kind": "tracking",
                "title": "Tracking at the scheduled point (linear twin)",
                "case": "problem",
                "tau": list(tr.delays.realised),
                "figures": ["tracking.png"],
                "metrics": []
                if tm is None
                else [
                    {"name": f"RMS {n} error", "value": tm.rms[n], "unit": ""} for n in ref.names
                ],
                "notes": [tr.verdict, tr.feedforward_note],
            }
        )
    im = simulate_linear(p, s.tau, "impulse", duration)
    twin_figure(im, fig_dir / "impulse.png", title=f"Impulse, {p.title}")
    figures["impulse.png"] = fig_dir / "impulse.png"
    dm = im.disturbance
    metrics = [
        {"name": "-Re s_dom at the point (rightmost root)", "value": -s.re_sdom, "unit": "1/s"}
    ]
    if dm is not None and dm.decay_rate is not None:
        metrics.insert(
            0, {"name": "decay rate of the impulse response", "value": dm.decay_rate, "unit": "1/s"}
        )
    if dm is not None and dm.settling_time is not None:
        metrics.append({"name": "settling time", "value": dm.settling_time, "unit": "s"})
    out.append(
        {
            "kind": "disturbance",
            "title": "Input impulse at the scheduled point (linear twin)",
            "case": "problem",
            "tau": list(im.delays.realised),
            "figures": ["impulse.png"],
            "metrics": metrics,
            "notes": [im.verdict]
            + (
                []
                if dm is None or dm.decay_rate is not None
                else [
                    "no decay rate: the response did not fit one "
                    "exponential envelope (noise or quantisation)"
                ]
            ),
        }
    )
    return out


def _entry(kind: str, title: str, run, figure: str, metrics: list) -> dict:
    """The report's entry of one cart-pendulum twin run."""
    return {
        "kind": kind,
        "title": title,
        "case": "problem",
        "tau": list(run.delays.realised),
        "figures": [figure],
        "metrics": metrics,
        "notes": [run.verdict],
    }
