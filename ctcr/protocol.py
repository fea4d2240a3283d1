"""What every CTCR stability map offers, whatever its number of delays.

:func:`ctcr.stability_map.stability_map` returns a :class:`ctcr.single.SingleDelayMap` for one
delay and a :class:`ctcr.stability_map.StabilityMap` for two. Both satisfy :class:`DelayMap`:
a caller that only needs a verdict at a point, the count at the origin, the remarks or the
stable measure uses these members and does not branch on the type. What genuinely differs
(intervals and crossings on a line, polygons and curves in a plane) stays on the classes.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["BOUNDARY_TOL", "DelayMap", "PointVerdict", "Verdict"]

# A point within this distance (seconds, relative to max(1, |tau|)) of a crossing is on the
# boundary: the crossings are polished to ~1e-12, so 1e-9 leaves three orders of safety.
BOUNDARY_TOL = 1e-9


class Verdict(StrEnum):
    """The stability of a delay system at one delay point (a string in JSON and text)."""

    STABLE = "stable"  # no characteristic root with Re s >= 0
    UNSTABLE = "unstable"  # a root with Re s > 0
    BOUNDARY = "boundary"  # a root on the imaginary axis (a crossing, or s = 0), none right of it
    INCONCLUSIVE = "inconclusive"  # the count could not be decided in floating point

    @classmethod
    def of_count(cls, unstable_roots: int) -> "Verdict":
        """STABLE for no unstable root, else UNSTABLE (off the boundary)."""
        return cls.STABLE if unstable_roots == 0 else cls.UNSTABLE


@dataclass(frozen=True)
class PointVerdict:
    """The stability of a delay system at one delay point, read off an exact map.

    Attributes
    ----------
    tau : tuple of float
        The delay point (one entry per delay).
    unstable_roots : int or None
        Number of characteristic roots with Re s > 0 there, counted with multiplicity; None
        when a crossing on the way from the origin could not be decided.
    verdict : Verdict
        ``"stable"`` (no unstable root, off the boundary), ``"unstable"`` (a root certainly
        right of the axis, whatever sits on it), ``"boundary"`` (within :data:`BOUNDARY_TOL`
        of a crossing, or a root at s = 0 for every delay, and no root certainly right of the
        axis) or ``"inconclusive"`` (the count could not be decided in floating point).
    reason : str
        Why the verdict is inconclusive, which root is on the axis (boundary, or unstable with
        a root on the axis as well), or a remark on how it was reached; empty otherwise.
    on_axis : tuple of str
        The roots on the imaginary axis at the point, in words (empty when none is).
    """

    tau: tuple
    unstable_roots: int | None
    verdict: Verdict
    reason: str = ""
    on_axis: tuple = ()


@runtime_checkable
class DelayMap(Protocol):
    """The members shared by the one-delay and the two-delay CTCR maps.

    Satisfied by :class:`ctcr.single.SingleDelayMap` and :class:`ctcr.stability_map.StabilityMap`
    (``isinstance(m, DelayMap)`` checks that the members exist, not their types).

    Attributes
    ----------
    delays : int
        Number of delays: 1 or 2.
    lo, hi : float or ndarray
        The mapped box: floats for one delay, arrays of two for two delays.
    unstable_roots_at_origin : int
        Number of roots with Re s > 0 of the delay-free system (all delays zero).
    zero_root : bool
        True when s = 0 is a characteristic root for every delay (the delay-free matrix
        A0 + sum A_k is singular): no point is asymptotically stable, every point is a boundary
        point.
    remarks : tuple of str
        The degenerate cases met while building the map, in words.
    stable_measure : float
        Measure of the stable set in the box: length (s) for one delay, area (s^2) for two.
    measure_unit : str
        Unit of ``stable_measure``: ``"s"`` or ``"s^2"``.
    """

    @property
    def delays(self) -> int: ...

    @property
    def lo(self) -> float | np.ndarray: ...

    @property
    def hi(self) -> float | np.ndarray: ...

    @property
    def unstable_roots_at_origin(self) -> int: ...

    @property
    def zero_root(self) -> bool: ...

    @property
    def remarks(self) -> tuple: ...

    @property
    def stable_measure(self) -> float: ...

    @property
    def measure_unit(self) -> str: ...

    def query(self, tau) -> PointVerdict:
        """The verdict and unstable-root count at the delay point ``tau``.

        Parameters
        ----------
        tau : float or sequence of float
            One non-negative delay per delay of the map.

        Returns
        -------
        PointVerdict
            "inconclusive" (count None, with a reason) rather than a guessed count.
        """
        ...

    def to_dict(self) -> dict:
        """Plain data (JSON-ready), the documented JSON of ``delaysched map``."""
        ...
