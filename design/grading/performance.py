"""Performance of a gain at its operating point, for any feedback-form plant: tracking errors
per named state, settling after an impulse disturbance, the H-infinity norm from the inputs to
the states. The cart-pendulum runs on its nonlinear twin, every other plant on the linear twin.

Constraint keys (``[design.constraints]``, checked by :mod:`problems.performance` and
:mod:`design.search.spec`)::

    tracking_rms = { angle = 0.01 }     # RMS of X_d - X per state, state units
    tracking_peak = { angle = 0.02 }    # peak of X_d - X per state
    settling_time = 3.0                 # s after the impulse, every state within the band
    hinf = 10.0       # sup_w sigma_max((i w I - A0 - sum A_k e^{-i w tau_k})^-1 B)
"""

from __future__ import annotations

from ctcr.hinf import HinfResult, hinf_norm

__all__ = ["GENERIC_KEYS", "evaluate_performance", "performance_violations", "problem_hinf"]

GENERIC_KEYS = ("tracking_rms", "tracking_peak", "settling_time", "hinf")
_CART_NAMES = {"x": ("rms_x_m", "peak_x_m"), "theta": ("rms_theta_rad", "peak_theta_rad")}


def problem_hinf(problem, tau) -> HinfResult:
    """The H-infinity norm of the problem's delayed closed loop from the plant inputs (an input
    disturbance, B) to the full state, at the delays ``tau`` (:func:`ctcr.hinf.hinf_norm`)."""
    return hinf_norm(problem.system, problem.plant_B, tau)


def _tracking(problem, tau, duration):
    if problem.model == "cart_pendulum":
        from design.twin.cart_pendulum import simulate

        r = simulate(problem, tau, "tracking", duration=duration)
        if r.tracking is None:
            return {"status": r.status, "verdict": r.verdict}
        t = r.tracking.to_dict()
        return {
            "status": r.status,
            "verdict": r.verdict,
            "rms": {k: t[v[0]] for k, v in _CART_NAMES.items()},
            "peak": {k: t[v[1]] for k, v in _CART_NAMES.items()},
        }
    from design.twin.linear import simulate_linear

    r = simulate_linear(problem, tau, "tracking", duration=duration)
    out = {"status": r.status, "verdict": r.verdict, "feedforward": r.feedforward}
    if r.tracking is not None:
        out |= {"rms": dict(r.tracking.rms), "peak": dict(r.tracking.peak)}
    return out


def _impulse(problem, tau, duration):
    if problem.model == "cart_pendulum":
        from design.twin.cart_pendulum import simulate

        r = simulate(problem, tau, "impulse", duration=duration)
    else:
        from design.twin.linear import simulate_linear

        r = simulate_linear(problem, tau, "impulse", duration=duration)
    d = r.disturbance
    return {
        "status": r.status,
        "verdict": r.verdict,
        "settling_time_s": None if d is None else d.settling_time,
        "decay_rate_per_s": None if d is None else d.decay_rate,
    }


def evaluate_performance(problem, tau, constraints: dict, duration: float) -> dict:
    """Plain data for the generic constraints present in ``constraints`` at the delays ``tau``:
    ``tracking`` (when a tracking bound is set), ``impulse`` (settling_time), ``hinf``."""
    out = {}
    if "tracking_rms" in constraints or "tracking_peak" in constraints:
        out["tracking"] = _tracking(problem, tau, duration)
    if "settling_time" in constraints:
        out["impulse"] = _impulse(problem, tau, None)
    if "hinf" in constraints:
        out["hinf"] = problem_hinf(problem, tau).to_dict()
    return out


def performance_violations(perf: dict | None, constraints: dict) -> list:
    """One line per generic constraint that fails (or cannot be evaluated) on ``perf``."""
    v = []
    perf = perf or {}
    for key, what in (("tracking_rms", "rms"), ("tracking_peak", "peak")):
        for name, bound in (constraints.get(key) or {}).items():
            tr = perf.get("tracking") or {}
            val = (tr.get(what) or {}).get(name)
            if val is None:
                why = tr.get("verdict", "no schedulable point")
                v.append(f"{key}.{name}: no tracking run ({why})")
            elif val > bound:
                v.append(f"{key}.{name}: {val:.4g} > {bound:.4g}")
    if "settling_time" in constraints:
        st = (perf.get("impulse") or {}).get("settling_time_s")
        if st is None:
            v.append("settling_time: not settled (or no impulse run)")
        elif st > constraints["settling_time"]:
            v.append(f"settling_time: {st:.4g} s > {constraints['settling_time']:.4g} s")
    if "hinf" in constraints:
        h = perf.get("hinf") or {}
        if h.get("value") is None:
            v.append(f"hinf: {h.get('reason', 'not computed (no schedulable point)')}")
        elif h["value"] > constraints["hinf"]:
            v.append(f"hinf: {h['value']:.4g} > {constraints['hinf']:.4g}")
    return v
