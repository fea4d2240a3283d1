"""The study's simulation section: twin runs at the scheduled point of any problem.

Each run goes through :func:`design.twin.simulate`, which puts the cart-pendulum on its
nonlinear twin and every other feedback-form plant on the sampled-data linear twin. Each entry
is plain data for the report: the scenario, the realised delays, the figures and the metrics.

The impulse entry sets three decay rates side by side: the twin's measured one, the sampled
loop's (the exact discrete-time closed loop with its delay buffers and the zero-order hold,
:mod:`design.grading.sampled`) and the continuous delay equation's -Re s_dom, with one sentence
on why the last differs (the hold's half sample on every line).
"""

from __future__ import annotations

from ctcr.sampled import sampled_roots

from design.grading.sampled import sampled_loop
from design.twin import TWIN_LABELS, simulate, tracked_states

__all__ = ["loop_comparison", "simulation_stage", "twin_simulations"]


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
    twin_rate = dm.decay_rate if dm is not None else None
    sampled, loop_note = loop_comparison(p, s.tau, s.re_sdom, twin_rate)
    metrics = [
        {"name": "-Re s_dom at the point (rightmost root)", "value": -s.re_sdom, "unit": u.rate}
    ]
    if sampled is not None:
        metrics.insert(0, sampled)
    if twin_rate is not None:
        metrics.insert(
            0, {"name": "decay rate of the impulse response", "value": twin_rate, "unit": u.rate}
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
            + ([loop_note] if loop_note else [])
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


def loop_comparison(p, tau, re_sdom: float, twin_rate: float | None) -> tuple:
    """``(metric, sentence)``: the sampled loop's decay rate at ``tau`` as a metric row
    (``-ln(rho) / Ts``, beside ``-Re s_dom``) and the sentence that says why the continuous
    root differs; ``(None, "")`` for a plant without a sample grid or a feedback form."""
    if getattr(p, "form", None) != "feedback" or p.sample_period is None:
        return None, ""
    loop, _ = sampled_loop(p, p.K, tau)
    r = sampled_roots(loop)
    rate = -r.decay_rate
    tag = "" if r.certified else " (not certified)"
    metric = {
        "name": "decay rate of the sampled loop, -ln(rho) / Ts (with the hold)" + tag,
        "value": rate,
        "unit": p.units.rate,
    }
    Ts = p.sample_period
    u = p.units
    gap = abs(rate / -re_sdom - 1) if re_sdom else 0.0
    seen = "" if twin_rate is None else f", the twin measures {twin_rate:.4g} {u.rate}"
    sentence = (
        f"The loop that runs decays at {rate:.4g} {u.rate} (its exact discrete-time closed loop), "
        f"the continuous delay equation at {-re_sdom:.4g} {u.rate} ({100 * gap:.2g} % apart)"
        f"{seen}: the zero-order hold adds about half a sample ({Ts / 2:.3g} {u.time}) of delay "
        "on every line, which the continuous equation leaves out."
    )
    return metric, sentence
