"""Metrics of a simulated run: tracking errors, the decay of a disturbance response (envelope
fit) and its settling time."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

__all__ = [
    "RunStatus",
    "StateTracking",
    "tracking_metrics",
    "EnvelopeFit",
    "envelope_decay",
    "log_linear_fit",
    "ImpulseMetrics",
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

    @classmethod
    def failed(cls, n_peaks: int, window: tuple, reason: str) -> EnvelopeFit:
        """A fit that could not be made (``ok`` False), with ``n_peaks`` and the ``reason``."""
        return cls(False, None, None, None, int(n_peaks), window, reason)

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
        return EnvelopeFit.failed(0, window, "no samples in the fit window")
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
        return EnvelopeFit.failed(
            len(pk_v), window, "fewer than three half-cycles in the fit window"
        )
    pk_t, pk_v = np.array(pk_t), np.array(pk_v)
    keep = pk_v >= max(floor * pk_v.max(), abs_floor)
    # past the last peak above the floor the envelope is noise; peaks under the floor before it
    # are the troughs of a beat between two modes and are left out too
    if keep.any():
        keep[int(np.nonzero(keep)[0][-1]) + 1 :] = False
    pk_t, pk_v = pk_t[keep], pk_v[keep]
    if pk_v.size < 3:
        return EnvelopeFit.failed(
            pk_v.size, window, "fewer than three envelope peaks above the noise floor"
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
class ImpulseMetrics:
    """The response to the impulse (disturbed run minus the same run without it), per state.

    ``peak`` is the largest ``|r_i|`` after the impulse's start, in the state's units;
    ``settling`` the time (s) after the start beyond which ``|r_i|`` stays within ``band``
    times its peak (``None``: not settled by the end of the run); ``decay`` the fit of each
    state's decay (:class:`EnvelopeFit`). ``decay_rate`` is the smallest fitted rate over the
    states whose fit counts (``r_squared >= r2_min``): every mode decays at least as fast as the
    dominant one, so a state in which faster modes still take part shows a larger apparent
    rate, and the slowest decay is the best estimate of ``-Re s_dominant`` (eq. (15)). At P4
    of case II, for instance, the cart error is still mixed with the pair at -0.153 +- 6.37i
    after 40 s while the pendulum error follows the dominant -0.093 +- 3.00i.

    ``r2_min`` is the twin's own acceptance of a fit: the linear twin's
    (:data:`design.twin.linear_metrics.R2_MIN`) sorts out fits into quantisation noise; the
    cart-pendulum's twin fits half-cycle peaks above ``fit_floor``, a decade above its noise
    floor (:class:`design.twin.settings.TwinSettings`), and accepts every fit (0).
    """

    impulse_time: float
    impulse_width: float
    band: float
    peak: dict
    settling: dict
    decay: dict
    r2_min: float

    def _counts(self, f: EnvelopeFit | None) -> bool:
        return f is not None and f.ok and f.r_squared is not None and f.r_squared >= self.r2_min

    @property
    def settling_time(self) -> float | None:
        """The longest settling time over the states (None when one has not settled)."""
        vals = list(self.settling.values())
        return None if any(v is None for v in vals) else max(vals)

    @property
    def decay_rate(self) -> float | None:
        """The smallest rate (1/s) over the states whose fit counts, None when none does."""
        rates = [f.rate for f in self.decay.values() if self._counts(f)]
        return min(rates) if rates else None

    def rate_of(self, name: str) -> float | None:
        """The fitted rate of state ``name`` when its fit counts, else None."""
        f = self.decay.get(name)
        return f.rate if self._counts(f) else None

    @property
    def time_constant(self) -> float | None:
        """``1 / decay_rate`` (s), gamma of eq. (15); None without a positive rate."""
        r = self.decay_rate
        return 1.0 / r if r is not None and r > 0 else None

    def to_dict(self) -> dict:
        return {
            "impulse_time_s": self.impulse_time,
            "impulse_width_s": self.impulse_width,
            "settle_band": self.band,
            "peak": dict(self.peak),
            "settling_s": dict(self.settling),
            "settling_time_s": self.settling_time,
            "decay_rate_per_s": self.decay_rate,
            "time_constant_s": self.time_constant,
            "decay": {k: f.to_dict() for k, f in self.decay.items()},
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
