"""Metrics of a linear-twin run, per named state: tracking errors, and the settling and decay
rate of the response to an impulse disturbance (:class:`design.twin.metrics.ImpulseMetrics`,
with the fit's acceptance :data:`R2_MIN`)."""

from __future__ import annotations

import numpy as np

from design.twin.metrics import (
    EnvelopeFit,
    ImpulseMetrics,
    StateTracking,
    envelope_decay,
    log_linear_fit,
    settling,
    tracking_metrics,
)

#: A fit of log|r| by one exponential counts when it explains this share of the variance: fits of
#: a response dominated by one mode give r^2 > 0.99 (ideal sensors, the three plants of
#: tests/test_linear_twin.py), fits into quantisation noise 0.002 to 0.29 (measured on the same
#: plants with their problem files' quantisers).
R2_MIN = 0.95

__all__ = ["ImpulseMetrics", "StateTracking", "fit_decay", "impulse_metrics", "tracking_metrics"]


def fit_decay(t, r, t_start: float, floor: float, abs_floor: float = 0.0) -> EnvelopeFit:
    """Decay rate of ``r(t)`` after ``t_start``, oscillating or not.

    An oscillating response (three or more envelope peaks above the floor) is fitted by
    :func:`design.twin.metrics.envelope_decay`. Otherwise the dominant root is real, the
    response keeps one sign after its last zero crossing, and ``log|r| = c - rate t`` is fitted
    by least squares on every sample from that crossing (or ``t_start``) on, up to the first
    one below ``floor`` times the largest ``|r|`` of that stretch (or below ``abs_floor``): for
    ``r ~ C exp(-sigma t)`` the slope is ``-sigma = Re s_dominant``.
    """
    t = np.asarray(t, dtype=float)
    r = np.asarray(r, dtype=float)
    fit = envelope_decay(t, r, t_start, floor=floor, abs_floor=abs_floor)
    if fit.ok:
        return fit
    sel = t >= t_start
    tt, rr = t[sel], r[sel]
    window = (float(t_start), float(t[-1]))
    if tt.size < 3 or not np.any(rr != 0.0):
        return EnvelopeFit.failed(0, window, "no response in the fit window")
    sign = np.sign(rr)
    change = np.nonzero(sign[1:] * sign[:-1] < 0)[0]
    a = int(change[-1]) + 1 if change.size else 0
    tt, rr = tt[a:], np.abs(rr[a:])
    if rr.size < 3 or rr.max() == 0.0:
        return EnvelopeFit.failed(0, window, "no response after the last zero crossing")
    j0 = int(np.argmax(rr))
    below = np.nonzero(rr[j0:] < max(floor * rr[j0], abs_floor))[0]
    j1 = j0 + (int(below[0]) if below.size else rr.size - j0)
    tt, rr = tt[j0:j1], rr[j0:j1]
    if rr.size < 10:
        return EnvelopeFit.failed(
            rr.size, window, "fewer than ten samples above the floor after the last zero crossing"
        )
    return log_linear_fit(tt, rr, "monotone tail")


def impulse_metrics(
    t,
    response,
    state_names,
    t0: float,
    width: float,
    band: float,
    fit_start: float,
    floor: float,
    noisy: bool = False,
) -> ImpulseMetrics:
    """Metrics of the impulse response; see :class:`ImpulseMetrics`.

    ``noisy``: the run has a quantiser, so the response (a difference of two runs) no longer
    decays to rounding but sinks into quantisation noise, which shows as jumps from one sample
    to the next; the fit stops at three times the 99th percentile of ``|r_k - r_(k-1)|`` in the
    fit window. For a smooth response that level is about ``3 |s| Ts`` of the peak (a few % for
    Ts |s| ~ 0.01), so the fit still spans three to four time constants. Without a quantiser
    the twin is linear, the sensor noise of the two runs cancels exactly, and only ``floor``
    applies.
    """
    peak, sett, decay = {}, {}, {}
    for i, n in enumerate(state_names):
        p, s = settling(t, response[:, i], t0, band)
        peak[n], sett[n] = p, s
        t_fit = t0 + width + fit_start
        abs_floor = 0.0
        if noisy:
            jumps = np.abs(np.diff(response[t >= t_fit, i]))
            abs_floor = 3.0 * float(np.percentile(jumps, 99)) if jumps.size else 0.0
        decay[n] = fit_decay(t, response[:, i], t_fit, floor, abs_floor)
    return ImpulseMetrics(t0, width, band, peak, sett, decay, R2_MIN)
