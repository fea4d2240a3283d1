"""Delays as a sampled-data rig realises them: whole samples, the inherent loop delay plus the
hold buffer that delay scheduling adds."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctcr.errors import InputError
from ctcr.system import check_delays

__all__ = ["DelayRealisation", "realise_delays"]


@dataclass(frozen=True)
class DelayRealisation:
    """A delay point as the rig realises it: whole samples, inherent part plus hold buffer.

    ``requested`` is the total delay per line (s), ``samples`` its rounding to the sample grid,
    ``realised = samples * sample_period``, ``hold_samples = samples - inherent_samples`` the
    hold buffer, ``rounding = realised - requested``.
    """

    requested: tuple
    realised: tuple
    samples: tuple
    inherent_samples: tuple
    hold_samples: tuple
    rounding: tuple
    sample_period: float

    @property
    def rounded(self) -> bool:
        """True when some requested delay was not a whole number of samples."""
        return any(abs(r) > 1e-12 for r in self.rounding)

    def to_dict(self) -> dict:
        return {
            "requested_s": list(self.requested),
            "realised_s": list(self.realised),
            "samples": list(self.samples),
            "inherent_samples": list(self.inherent_samples),
            "hold_samples": list(self.hold_samples),
            "rounding_s": list(self.rounding),
            "rounded": self.rounded,
            "sample_period_s": self.sample_period,
        }


def realise_delays(problem, tau, field_name: str = "tau") -> DelayRealisation:
    """Round the total delays ``tau`` to the problem's sample grid and split off the inherent part.

    A delay shorter than the inherent delay of its line cannot be realised by a hold buffer
    (delay scheduling only prolongs): :class:`InputError` naming ``field_name``.
    """
    m = problem.system.m
    arr = check_delays(tau, m, field_name)
    ts = problem.sample_period if problem.sample_period is not None else 1e-3
    inherent = problem.inherent if problem.inherent is not None else (0.0,) * m
    unit = problem.units.time
    for k, (t, i) in enumerate(zip(arr, inherent)):
        if t < i - 1e-12:
            name = problem.system.names[k]
            raise InputError(
                field_name,
                tau.tolist() if isinstance(tau, np.ndarray) else tau,
                f"{name} = {t:g} {unit} is shorter than the inherent delay {i:g} {unit} of "
                "its line; a hold buffer can only prolong a delay",
            )
    samples = tuple(int(round(t / ts)) for t in arr)
    inh = tuple(int(round(i / ts)) for i in inherent)
    realised = tuple(n * ts for n in samples)
    return DelayRealisation(
        requested=tuple(float(t) for t in arr),
        realised=realised,
        samples=samples,
        inherent_samples=inh,
        hold_samples=tuple(n - i for n, i in zip(samples, inh)),
        rounding=tuple(r - t for r, t in zip(realised, arr)),
        sample_period=float(ts),
    )
