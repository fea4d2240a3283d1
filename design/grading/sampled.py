"""The loop that runs: a candidate's sampled-data closed loop beside its continuous delay
equation, and the rule that says which of the two grades it.

The rig (and the linear twin, :mod:`design.twin.linear`) samples the state every ``Ts``, delays
each feedback line by a whole number of samples (``round(tau / Ts)``, as
:func:`design.twin.realise_delays` rounds) and holds the input over each sample. Its exact
discrete-time closed loop is :class:`ctcr.sampled.SampledLoop`, built here from the problem's
plant, gain and lines with the twin's own gain blocks (:func:`design.twin.linear.gain_terms`),
so the two cannot disagree about which gain acts on which delay. Its spectral radius gives the
decay rate ``ln(rho) / Ts``, set beside the continuous Re s_dom that CTCR and the certified
roots analyse. The hold adds about half a sample of delay to every line; where a root is
sensitive to the delay (an abscissa optimum, with its coalesced roots, is the extreme) that half
sample moves it by far more than ``Ts |s| / 2``: on the servo of tests/test_sampled_loop.py the
continuous -31.2 1/s is -24.3 1/s once the hold is counted.

Which loop grades (``[design] loop``)
    ``"sampled"``: the sampled loop's certified decay rate; ``"continuous"``: the continuous
    Re s_dom; ``"auto"`` (the default): the sampled loop where the sample period is not
    negligible against the dominant time constant, ``Ts |Re s_dom| > AUTO_THRESHOLD``, else
    the continuous one. Below the threshold the half sample is less than a hundredth of a time
    constant. That is a scale argument, not a bound: the hold moves a root by about
    ``|d Re s / d tau| Ts / 2``, and the sensitivity can be large. Measured on the problems/
    plants at their points (continuous against sampled rate): 0.01 % to 1.2 % where
    ``Ts |Re s_dom|`` is 0.002 to 0.01 (DC servo, quarter-car, two-mass-spring, tank), 3.5 % at
    0.021 (maglev, point A), and 3 % at 0.0009 on the DC servo's unstable point "long", whose
    rate is small against its sensitivity; at the abscissa optima of
    tests/test_sampled_loop.py, 17 % to 28 % at 0.028 to 0.21. The rule is applied per
    candidate, and the record says which loop decided and why. A sampled rate that cannot be
    certified never decides: the continuous root does, and the record says so.

What the grade records (``Candidate.sampled``)
    ``loop`` (the loop that decides), ``why``, ``samples`` (delay per line in samples),
    ``sample_period_s``, ``continuous_re_sdom``, and the sampled loop's
    :meth:`ctcr.sampled.SampledRoots.to_dict` figures (``decay_rate_per_s``, ``rho``,
    ``certified``, ``method``, ``size``, ...). The sampled loop is computed whenever it decides,
    and otherwise where it is cheap (an augmented state of at most
    :data:`ctcr.sampled.DENSE_MAX`); a long buffer that does not decide is left uncomputed and
    the record says so.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ctcr.errors import InputError
from ctcr.sampled import DENSE_MAX, SampledLoop, SampledRoots, sampled_roots

from design.twin import realise_delays
from design.twin.linear import gain_terms

__all__ = [
    "AUTO_THRESHOLD",
    "LOOPS",
    "check_loop",
    "deciding_loop",
    "sampled_loop",
    "sampled_record",
    "sampled_rate_gradient",
]

#: The values of ``[design] loop``.
LOOPS = ("auto", "sampled", "continuous")

#: ``auto`` grades on the sampled loop where ``Ts |Re s_dom|`` exceeds this (module docstring).
AUTO_THRESHOLD = 0.02


def check_loop(value, field: str = "design.loop") -> str:
    """``value`` if it is one of :data:`LOOPS`, else an :class:`InputError` naming ``field``."""
    if not isinstance(value, str) or value not in LOOPS:
        raise InputError(field, value, f"must be one of {', '.join(LOOPS)}")
    return value


def sampled_loop(problem, K, tau, tau_field: str = "tau") -> tuple[SampledLoop, tuple]:
    """The sampled loop of gain ``K`` on the feedback-form ``problem`` at the delays ``tau``
    (s, rounded to the sample grid as the twin rounds them), and the delays in samples."""
    if getattr(problem, "form", None) != "feedback":
        raise InputError("problem", getattr(problem, "title", problem), "needs a feedback form")
    cand = problem.with_gain(np.asarray(K, dtype=float), 1.0)
    # the rig's own delays: a point shorter than a line's inherent delay is that line's delay
    if cand.inherent is not None:
        own = tuple(min(a, float(b)) for a, b in zip(cand.inherent, tau))
        if own != tuple(cand.inherent):
            cand = replace(cand, inherent=own)
    delays = realise_delays(cand, tau, tau_field)
    terms = gain_terms(cand, delays)
    loop = SampledLoop.from_continuous(
        cand.plant_A, cand.plant_B, delays.sample_period, terms or [(np.zeros_like(cand.K), 0)]
    )
    return loop, tuple(delays.samples)


def deciding_loop(setting: str, Ts: float, re_sdom: float | None) -> tuple[str, str]:
    """``(loop, why)``: the loop that grades under ``setting`` at a continuous Re s_dom
    (module docstring), before the sampled loop's certificate is known."""
    if setting in ("sampled", "continuous"):
        return setting, f"[design] loop = {setting!r}"
    if re_sdom is None or not math.isfinite(re_sdom):
        return "continuous", "no continuous Re s_dom to compare the sample period with"
    x = Ts * abs(re_sdom)
    if x > AUTO_THRESHOLD:
        return (
            "sampled",
            f"Ts |Re s_dom| = {x:.3g} > {AUTO_THRESHOLD:g}: the hold's half sample counts",
        )
    return "continuous", f"Ts |Re s_dom| = {x:.3g} <= {AUTO_THRESHOLD:g}: the hold is negligible"


def sampled_record(problem, K, tau, re_sdom: float | None, setting: str = "auto") -> dict:
    """What a grade records of the sampled loop at the operating point ``tau`` (plain data; see
    the module docstring), with the loop that decides."""
    Ts = problem.sample_period or 1e-3
    loop_name, why = deciding_loop(setting, Ts, re_sdom)
    loop, samples = sampled_loop(problem, K, tau)
    rec = {
        "loop": loop_name,
        "why": why,
        "samples": [int(s) for s in samples],
        "sample_period_s": float(Ts),
        "continuous_re_sdom": re_sdom,
    }
    if loop_name == "continuous" and loop.size > DENSE_MAX:
        return rec | {
            "decay_rate_per_s": None,
            "certified": None,
            "size": loop.size,
            "notes": [f"not computed: {loop.size} augmented states, and the loop does not decide"],
        }
    roots: SampledRoots = sampled_roots(loop)
    rec |= roots.to_dict()
    if loop_name == "sampled" and not roots.certified:
        rec["loop"] = "continuous"
        rec["why"] = why + "; the sampled rate is not certified, so the continuous root decides"
    return rec


def sampled_rate_gradient(problem, K, tau, count: int = 1) -> list:
    """The decay rates (1/s) of the sampled loop's ``count`` slowest modes at ``tau`` (one per
    conjugate pair, slowest first) and their gradients in the entries of ``K`` (p x n), as
    ``[(rate, G)]``: each mode's rate gradient per delay group (:meth:`ctcr.sampled.SampledLoop.
    rate_gradient`) mapped back through the lines, ``G_line = K S_line`` (measurement lines,
    the columns of K) or ``R_line K`` (actuation lines, the rows). The rates are not certified
    (a descent's inner evaluations): the caller certifies its final gain by grading it."""
    loop, samples = sampled_loop(problem, K, tau)
    r = sampled_roots(loop, count=2 * count + 2, certify=False)
    K = np.asarray(K, dtype=float)
    p, n = K.shape
    size = n if problem.line_kind == "measurement" else p
    assigned = np.zeros(size, dtype=int)
    for k, group in enumerate(problem.lines):
        for i in group:
            assigned[i] = samples[k]
    wanted = sorted(set(assigned.tolist()))
    modes = [z for z in r.z if z.imag >= 0][:count]
    out = []
    for z in modes:
        by = dict(zip(wanted, loop.rate_gradient(z, wanted)))
        G = np.zeros_like(K)
        for i in range(size):
            g = by[int(assigned[i])]
            if problem.line_kind == "measurement":
                G[:, i] = g[:, i]
            else:
                G[i, :] = g[i, :]
        out.append((float(np.log(abs(z)) / r.sample_period), G))
    return out
