"""Metrics of a simulated run: tracking errors, the decay of a disturbance response (envelope
fit) and its settling time."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np

__all__ = [
    "RunStatus",
    "StateTracking",
    "tracking_metrics",
    "TrackingMetrics",
    "EnvelopeFit",
    "envelope_decay",
    "log_linear_fit",
    "DisturbanceMetrics",
    "settling",
]


class RunStatus(StrEnum):
    """How a simulated run ended: every sample computed, or stopped where the state diverged."""

    COMPLETED = "completed"
    DIVERGED = "diverged"


@dataclass(frozen=True)
class StateTracking:
    """Peak and RMS of ``X_d - X`` per state over ``window`` (s), in the states' units."""

    window: tuple
    peak: dict
    rms: dict

    def to_dict(self) -> dict:
        return {"window_s": list(self.window), "peak": dict(self.peak), "rms": dict(self.rms)}


def tracking_metrics(t, error, state_names, t_from: float) -> StateTracking:
    """Peak and RMS of each column of ``error`` (one per name) over ``t >= t_from``."""
    sel = t >= t_from
    e = error[sel]
    peak = {n: float(np.abs(e[:, i]).max()) for i, n in enumerate(state_names)}
    rms = {n: float(np.sqrt(np.mean(e[:, i] ** 2))) for i, n in enumerate(state_names)}
    return StateTracking((float(t_from), float(t[-1])), peak, rms)


@dataclass(frozen=True)
class TrackingMetrics:
    """Peak and RMS tracking errors over ``window`` (s), in m (x) and rad (theta)."""

    window: tuple
    peak_x: float
    rms_x: float
    peak_theta: float
    rms_theta: float

    def to_dict(self) -> dict:
        return {
            "window_s": list(self.window),
            "peak_x_m": self.peak_x,
            "rms_x_m": self.rms_x,
            "peak_theta_rad": self.peak_theta,
            "rms_theta_rad": self.rms_theta,
            "peak_theta_deg": math.degrees(self.peak_theta),
            "rms_theta_deg": math.degrees(self.rms_theta),
        }


@dataclass(frozen=True)
class EnvelopeFit:
    """Decay rate of an oscillation's envelope: ``log|peak_i| ~ intercept - rate * t_i``.

    ``rate`` is in 1/s (positive: decaying), to be compared with ``-Re s_dominant``;
    ``time_constant = 1 / rate`` is the paper's gamma of eq. (15). ``ok`` is False (with a
    ``reason``) when fewer than three peaks stand above the noise floor.
    """

    ok: bool
    rate: float | None
    intercept: float | None
    r_squared: float | None
    n_peaks: int
    window: tuple
    reason: str = ""

    @property
    def time_constant(self) -> float | None:
        if not self.ok or self.rate is None or self.rate <= 0:
            return None
        return 1.0 / self.rate

    def to_dict(self) -> dict:
        return {
            "ok": self.ok,
            "rate_per_s": self.rate,
            "time_constant_s": self.time_constant,
            "intercept": self.intercept,
            "r_squared": self.r_squared,
            "n_peaks": self.n_peaks,
            "window_s": list(self.window),
            "reason": self.reason,
        }


def envelope_decay(
    t, r, t_start: float, t_end: float | None = None, floor: float = 0.02, abs_floor: float = 0.0
) -> EnvelopeFit:
    """Fit the decay rate of the envelope of an oscillating signal ``r(t)``.

    The envelope is sampled by the largest ``|r|`` of every half-cycle (the stretch between two
    sign changes) that starts after ``t_start``; a half-cycle maximum is a point of the envelope
    of a decaying oscillation up to a phase error that shrinks with the damping ratio. The peaks
    above ``max(floor * largest peak, abs_floor)`` are fitted by least squares as
    ``log|peak| = c - rate t``. For a response dominated by one root pair ``s = -sigma +- i w``
    the envelope is ``C exp(-sigma t)``, so ``rate`` estimates ``-Re s_dominant`` (eq. (15));
    a subdominant pair biases it by about ``(sigma_2 - sigma_1)`` times its relative amplitude.
    """
    t = np.asarray(t, dtype=float)
    r = np.asarray(r, dtype=float)
    t_end = float(t[-1]) if t_end is None else float(t_end)
    sel = (t >= t_start) & (t <= t_end)
    tt, rr = t[sel], r[sel]
    window = (float(t_start), float(t_end))
    if tt.size < 3:
        return EnvelopeFit(False, None, None, None, 0, window, "no samples in the fit window")
    sign = np.sign(rr)
    change = np.nonzero(sign[1:] * sign[:-1] < 0)[0] + 1
    bounds = np.concatenate([[0], change, [rr.size]])
    pk_t, pk_v = [], []
    # the first and last stretches are cut by the window: their maxima are not envelope points
    for a, b in zip(bounds[1:-2], bounds[2:-1]):
        if b - a < 1:
            continue
        j = a + int(np.argmax(np.abs(rr[a:b])))
        pk_t.append(tt[j])
        pk_v.append(abs(rr[j]))
    if len(pk_v) < 3:
        return EnvelopeFit(
            False,
            None,
            None,
            None,
            len(pk_v),
            window,
            "fewer than three half-cycles in the fit window",
        )
    pk_t, pk_v = np.array(pk_t), np.array(pk_v)
    keep = pk_v >= max(floor * pk_v.max(), abs_floor)
    # past the last peak above the floor the envelope is noise; peaks under the floor before it
    # are the troughs of a beat between two modes and are left out too
    if keep.any():
        keep[int(np.nonzero(keep)[0][-1]) + 1 :] = False
    pk_t, pk_v = pk_t[keep], pk_v[keep]
    if pk_v.size < 3:
        return EnvelopeFit(
            False,
            None,
            None,
            None,
            int(pk_v.size),
            window,
            "fewer than three envelope peaks above the noise floor",
        )
    return log_linear_fit(pk_t, pk_v)


def log_linear_fit(t, v, reason: str = "") -> EnvelopeFit:
    """The least-squares fit ``log v = intercept - rate t`` over the samples (all v > 0), with
    its coefficient of determination."""
    y = np.log(v)
    slope, icpt = np.polyfit(t, y, 1)
    resid = y - (icpt + slope * t)
    ss = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum(resid**2)) / ss if ss > 0 else 1.0
    return EnvelopeFit(
        True, float(-slope), float(icpt), r2, int(v.size), (float(t[0]), float(t[-1])), reason
    )


@dataclass(frozen=True)
class DisturbanceMetrics:
    """The response to the impulse: disturbed run minus the same run without the impulse.

    Peaks in m and rad; settling times (s after the impulse's start) are the last time the
    response exceeds ``band`` times its peak, ``None`` when it has not settled by the end of the
    run; decay fits per signal. ``decay_rate`` is the smaller of the two fitted rates: every
    mode decays at least as fast as the dominant one, so a signal in which faster modes still
    take part shows a larger apparent rate, and the slower envelope is the better estimate of
    ``-Re s_dominant`` (at P4 of case II the cart error is still mixed with the pair at
    -0.153 +- 6.37i after 40 s, the pendulum error follows the dominant -0.093 +- 3.00i).
    ``time_constant`` is its inverse, gamma of eq. (15).
    """

    impulse_time: float
    impulse_width: float
    band: float
    peak_x: float
    peak_theta: float
    settling_x: float | None
    settling_theta: float | None
    decay_x: EnvelopeFit
    decay_theta: EnvelopeFit

    @property
    def settling_time(self) -> float | None:
        if self.settling_x is None or self.settling_theta is None:
            return None
        return max(self.settling_x, self.settling_theta)

    @property
    def decay_rate(self) -> float | None:
        rates = [f.rate for f in (self.decay_x, self.decay_theta) if f.ok]
        return min(rates) if rates else None

    @property
    def time_constant(self) -> float | None:
        rate = self.decay_rate
        return 1.0 / rate if rate is not None and rate > 0 else None

    def to_dict(self) -> dict:
        return {
            "impulse_time_s": self.impulse_time,
            "impulse_width_s": self.impulse_width,
            "settle_band": self.band,
            "peak_x_m": self.peak_x,
            "peak_theta_rad": self.peak_theta,
            "settling_x_s": self.settling_x,
            "settling_theta_s": self.settling_theta,
            "settling_time_s": self.settling_time,
            "decay_rate_per_s": self.decay_rate,
            "time_constant_s": self.time_constant,
            "decay_x": self.decay_x.to_dict(),
            "decay_theta": self.decay_theta.to_dict(),
        }


def settling(t, r, t0, band):
    sel = t >= t0
    tt, rr = t[sel], np.abs(r[sel])
    peak = float(rr.max()) if rr.size else 0.0
    if peak == 0.0:
        return peak, 0.0
    above = np.nonzero(rr > band * peak)[0]
    last = int(above[-1])
    if last >= rr.size - 1:
        return peak, None
    return peak, float(tt[last + 1] - t0)
