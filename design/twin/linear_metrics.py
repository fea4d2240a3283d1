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

#: The largest number of modes the matrix-pencil fit (:func:`pencil_decay`) separates: the
#: dominant pair or root and what still shows of the next two (a pair and a real root, or two
#: pairs); more would fit the noise of a quantised run.
PENCIL_MODES = 4

#: A pencil fit is taken when its modes explain this share of the response's variance over the
#: fit window (on ideal sensors they explain it to rounding; a response sunk into quantisation
#: noise is left to the envelope or tail fits and their R2_MIN).
PENCIL_R2 = 0.999

#: A mode whose share of the response's energy over the window is below this is not the
#: dominant one however slowly it decays (a pencil's spare mode fits a trace of noise or of
#: the impulse's start).
PENCIL_SHARE = 1e-3

#: A fit of log|r| by one exponential counts when it explains this share of the variance: fits of
#: a response dominated by one mode give r^2 > 0.99 (ideal sensors, the three plants of
#: tests/test_linear_twin.py), fits into quantisation noise 0.002 to 0.29 (measured on the same
#: plants with their problem files' quantisers).
R2_MIN = 0.95

__all__ = [
    "ImpulseMetrics",
    "StateTracking",
    "fit_decay",
    "impulse_metrics",
    "pencil_decay",
    "tracking_metrics",
]


def pencil_decay(
    t, r, t_start: float, floor: float, abs_floor: float = 0.0, modes: int = PENCIL_MODES
) -> EnvelopeFit:
    """Decay rate of the dominant mode of ``r(t)`` after ``t_start`` by the matrix pencil.

    A sampled sum of modes ``r_k = sum_j c_j z_j^k`` (a real root gives one ``z_j > 0``, a pair
    ``s = -sigma +- i w`` two conjugate ``z_j = exp(s h)``) makes a Hankel matrix of rank equal
    to the number of modes, and its modes are the eigenvalues of the pencil of its shifted
    dominant right singular vectors (Hua & Sarkar 1990). The window runs from ``t_start`` to
    the last sample above ``max(floor * peak, abs_floor)``; the samples are thinned to at most
    400 (stride ``q``, so ``h = q Ts``) and the pencil's rank is that of the singular values
    above ``1e-7`` of the largest, at most ``modes``. The amplitudes follow by least squares;
    the dominant mode is the slowest-decaying one that holds at least :data:`PENCIL_SHARE` of
    the window's energy, and ``rate = -ln|z| / h``. A slow complex pair (fewer half-cycles in
    the window than an envelope needs) is then fitted as the pair it is, not as a real root,
    and a subdominant mode still present in the window is fitted beside it instead of biasing
    the rate. ``r_squared`` is the share of the window's variance the modes explain.

    References
    ----------
    Y. Hua, T. K. Sarkar, "Matrix pencil method for estimating parameters of exponentially
    damped/undamped sinusoids in noise", IEEE Trans. ASSP 38(5), 1990.
    """
    t = np.asarray(t, dtype=float)
    r = np.asarray(r, dtype=float)
    sel = t >= t_start
    tt, rr = t[sel], r[sel]
    window = (float(t_start), float(t[-1]))
    if tt.size < 20 or not np.any(rr != 0.0):
        return EnvelopeFit.failed(0, window, "no response in the fit window")
    above = np.nonzero(np.abs(rr) >= max(floor * np.abs(rr).max(), abs_floor))[0]
    tt, rr = tt[: above[-1] + 1], rr[: above[-1] + 1]
    q = max(1, rr.size // 400)
    y, ty = rr[::q], tt[::q]
    N = y.size
    if N < 20:
        return EnvelopeFit.failed(N, window, "fewer than twenty samples above the floor")
    h = float(ty[1] - ty[0])
    L = N // 3
    Y = np.lib.stride_tricks.sliding_window_view(y, L + 1)
    _, S, Vh = np.linalg.svd(Y, full_matrices=False)
    M = int(min(modes, max(1, np.sum(S > 1e-7 * S[0]))))
    V = Vh[:M].conj().T
    z = np.linalg.eigvals(np.linalg.pinv(V[:-1]) @ V[1:])
    k = np.arange(N)
    P = z[None, :] ** k[:, None]
    c = np.linalg.lstsq(P, y.astype(complex), rcond=None)[0]
    fit = (P @ c).real
    ss = float(np.sum((y - y.mean()) ** 2))
    r2 = 1.0 - float(np.sum((y - fit) ** 2)) / ss if ss > 0 else 0.0
    energy = np.sum(np.abs(P * c[None, :]) ** 2, axis=0)
    share = energy / max(float(energy.sum()), np.finfo(float).tiny)
    live = (share >= PENCIL_SHARE) & (np.abs(z) > 0)
    if not live.any():
        return EnvelopeFit.failed(N, window, "no mode of the pencil holds the response")
    zd = z[live][np.argmax(np.abs(z[live]))]
    rate = float(-np.log(np.abs(zd)) / h)
    kind = "pair" if abs(zd.imag) > 1e-9 * abs(zd) else "real root"
    return EnvelopeFit(
        True,
        rate,
        float(np.log(np.abs(c[live]).max())),
        r2,
        int(N),
        (float(ty[0]), float(ty[-1])),
        f"matrix pencil, {M} modes, dominant {kind}",
    )


def fit_decay(t, r, t_start: float, floor: float, abs_floor: float = 0.0) -> EnvelopeFit:
    """Decay rate of ``r(t)`` after ``t_start``, oscillating or not.

    First the matrix pencil (:func:`pencil_decay`), taken when its modes explain the window
    (``r_squared >= PENCIL_R2``): it fits a slow complex pair as a pair and separates a
    subdominant mode from the dominant one. Otherwise (a response sunk into quantisation noise)
    an oscillating response (three or more envelope peaks above the floor) is fitted by
    :func:`design.twin.metrics.envelope_decay`, except that one whose pencil finds a dominant
    pair with ``r_squared >= R2_MIN`` keeps the pencil's fit (the tail fit would take its last
    half-cycle for a real root, the envelope count the noise's zero crossings as half-cycles);
    and a response that keeps one sign after its
    last zero crossing by ``log|r| = c - rate t``, least squares on every sample from that
    crossing (or ``t_start``) on, up to the first one below ``floor`` times the largest ``|r|``
    of that stretch (or below ``abs_floor``): for ``r ~ C exp(-sigma t)`` the slope is
    ``-sigma = Re s_dominant``.
    """
    t = np.asarray(t, dtype=float)
    r = np.asarray(r, dtype=float)
    pen = pencil_decay(t, r, t_start, floor, abs_floor)
    if pen.ok and pen.r_squared >= PENCIL_R2:
        return pen
    if pen.ok and pen.reason.endswith("dominant pair") and pen.r_squared >= R2_MIN:
        # a complex pair under noise: its pencil fit, never the tail fit (which would take the
        # last half-cycle for a real root) nor an envelope of the noise's zero crossings
        return pen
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
