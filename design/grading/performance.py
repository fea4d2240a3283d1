"""Performance of a gain at its operating point, for any feedback-form plant: tracking errors
per named state, settling after an impulse disturbance, the H-infinity norm from the inputs to
the states. Each run goes through :func:`design.twin.simulate`, which picks the plant's twin.

Constraint keys (``[design.constraints]``, checked by :mod:`problems.performance` and
:mod:`design.search.spec`)::

    tracking_rms = { angle = 0.01 }     # RMS of X_d - X per state, state units
    tracking_peak = { angle = 0.02 }    # peak of X_d - X per state
    settling_time = 3.0                 # s after the impulse, every state within the band
    hinf = 10.0       # sup_w sigma_max(C (i w I - A0 - sum A_k e^{-i w tau_k})^-1 B_w + D)
    hinf_output = { C = [[1, 0]], D = [[0]], inputs = ["u1"] }  # default: C = I, D = 0, all

The plain data of :func:`evaluate_performance` is the grade's one record of these measures
(:attr:`design.grading.results.Grade.performance`): ``tracking`` (``status``, ``verdict``,
``feedforward``, ``window_s``, ``rms`` and ``peak`` per state), ``impulse``, ``hinf``.
"""

from __future__ import annotations

from ctcr.hinf import HinfResult, hinf_norm

from design.twin import simulate, tracked_states

__all__ = [
    "GENERIC_KEYS",
    "evaluate_performance",
    "performance_violations",
    "problem_hinf",
    "tracking_run",
]

GENERIC_KEYS = ("tracking_rms", "tracking_peak", "settling_time", "hinf")


def problem_hinf(problem, tau, output: dict | None = None) -> HinfResult:
    """The H-infinity norm of the problem's delayed closed loop at the delays ``tau``
    (:func:`ctcr.hinf.hinf_norm`): from a disturbance at the plant inputs (B) to the full state,
    or, with ``output`` (``design.constraints.hinf_output`` as
    :func:`problems.performance.parse_hinf_output` gives it), from the inputs it names (their
    columns of B) to ``z = C x + D w``."""
    if output is None:
        return hinf_norm(problem.system, problem.plant_B, tau)
    cols = [problem.input_names.index(name) for name in output["inputs"]]
    return hinf_norm(problem.system, problem.plant_B[:, cols], tau, C=output["C"], D=output["D"])


def tracking_run(problem, tau, duration) -> dict:
    """Plain data of the tracking run on the plant's twin at the delays ``tau``: ``status``,
    ``verdict``, ``feedforward``, and (unless the run diverged) ``window_s`` with the ``rms``
    and ``peak`` tracking error per state."""
    r = simulate(problem, at=tau, scenario="tracking", duration=duration)
    out = {"status": r.status, "verdict": r.verdict, "feedforward": r.feedforward}
    if r.tracking is not None:
        out |= {
            "window_s": list(r.tracking.window),
            "rms": dict(r.tracking.rms),
            "peak": dict(r.tracking.peak),
        }
    return out


def _impulse(problem, tau, duration):
    r = simulate(problem, at=tau, scenario="impulse", duration=duration)
    d = r.disturbance
    return {
        "status": r.status,
        "verdict": r.verdict,
        "settling_time_s": None if d is None else d.settling_time,
        "decay_rate_per_s": None if d is None else d.decay_rate,
    }


def evaluate_performance(
    problem, tau, constraints: dict, duration: float, tracking: dict | None = None
) -> dict:
    """Plain data of the performance at the delays ``tau``: ``tracking`` (whenever the twin has
    a reference to track, :func:`design.twin.tracked_states`, or a tracking bound is set; the
    given ``tracking`` entry instead of the run when one is given, e.g. the frequency-response
    filter's, :func:`design.grading.tracking.frequency_filter`), ``impulse`` (when
    ``settling_time`` is bounded) and ``hinf`` (when ``hinf`` is)."""
    out = {}
    if tracking is not None:
        out["tracking"] = tracking
    elif tracked_states(problem) or "tracking_rms" in constraints or "tracking_peak" in constraints:
        out["tracking"] = tracking_run(problem, tau, duration)
    if "settling_time" in constraints:
        out["impulse"] = _impulse(problem, tau, None)
    if "hinf" in constraints:
        out["hinf"] = problem_hinf(problem, tau, constraints.get("hinf_output")).to_dict()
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
