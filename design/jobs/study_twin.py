"""The study's simulation section: twin runs at the scheduled point of any problem.

Each run goes through :func:`design.twin.simulate`, which puts the cart-pendulum on its
nonlinear twin and every other feedback-form plant on the sampled-data linear twin. Each entry
is plain data for the report: the scenario, the realised delays, the figures and the metrics.
"""

from __future__ import annotations

from design.twin import TWIN_LABELS, simulate, tracked_states

__all__ = ["simulation_stage", "twin_simulations"]


def simulation_stage(p, s, fig_dir, figures):
    """Twin runs at the scheduled point: (entries, skip reason)."""
    if s is None or not s.feasible:
        return [], "no scheduled point to simulate at"
    return twin_simulations(p, s, fig_dir, figures), ""


def twin_simulations(p, s, fig_dir, figures) -> list:
    """Tracking (when the plant's twin has a reference) and an input impulse at the scheduled
    point ``s.tau``, each over the problem's ``simulation.duration`` (default 10 time units);
    units are the problem's (the states' from its ``[units]``, the twin's own on the
    cart-pendulum)."""
    from reports.sim_figures import twin_figure  # lazy: matplotlib

    out = []
    u = p.units
    if tracked_states(p):
        tr = simulate(p, at=s.tau, scenario="tracking")
        twin_figure(tr, fig_dir / "tracking.png", title=f"Tracking, {p.title}")
        figures["tracking.png"] = fig_dir / "tracking.png"
        tm = tr.tracking
        units = dict(zip(tr.state_names, tr.state_units))
        out.append(
            {
                "kind": "tracking",
                "title": f"Tracking at the scheduled point ({TWIN_LABELS[tr.twin]})",
                "case": "problem",
                "tau": list(tr.delays.realised),
                "figures": ["tracking.png"],
                "metrics": []
                if tm is None
                else [
                    {"name": f"RMS {n} error", "value": tm.rms[n], "unit": units[n]}
                    for n in tr.tracked
                ],
                "notes": [tr.verdict, tr.feedforward_note],
            }
        )
    im = simulate(p, at=s.tau, scenario="impulse")
    twin_figure(im, fig_dir / "impulse.png", title=f"Impulse, {p.title}")
    figures["impulse.png"] = fig_dir / "impulse.png"
    dm = im.disturbance
    metrics = [
        {"name": "-Re s_dom at the point (rightmost root)", "value": -s.re_sdom, "unit": u.rate}
    ]
    if dm is not None and dm.decay_rate is not None:
        metrics.insert(
            0,
            {"name": "decay rate of the impulse response", "value": dm.decay_rate, "unit": u.rate},
        )
    if dm is not None and dm.settling_time is not None:
        metrics.append({"name": "settling time", "value": dm.settling_time, "unit": u.time})
    out.append(
        {
            "kind": "disturbance",
            "title": f"Input impulse at the scheduled point ({TWIN_LABELS[im.twin]})",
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
