"""The LTI multiple-time-delay system.

    x'(t) = A0 x(t) + sum_k A_k x(t - tau_k)

built from raw matrices or from a feedback form (plant A, B; gain K; each delay attached to a set
of measurement lines, i.e. columns of K, or of actuation lines, i.e. rows of K).

References
----------
N. Olgac, R. Sipahi, "An exact method for the stability analysis of time-delayed LTI systems",
IEEE TAC 47(5), 2002 (the system class, eq. (1)).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .errors import InputError

__all__ = ["DelaySystem", "as_matrix", "check_delays", "check_number"]


#: Largest accepted magnitude of a matrix entry: squares and products of entries (Kronecker
#: sums, determinants, Newton steps) must stay far below the double-precision limit 1.8e308.
MAX_ENTRY = 1e100


def _has_bool(value) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype == bool
    if isinstance(value, (list, tuple)):
        return any(_has_bool(v) for v in value)
    return False


def as_matrix(
    value, field: str, *, rows: int | None = None, cols: int | None = None, square: bool = False
) -> np.ndarray:
    """A finite real 2-D float array, or an :class:`InputError` naming ``field``.

    Booleans are refused (``true`` is not the number 1 in a matrix), and so are entries beyond
    :data:`MAX_ENTRY` in magnitude, whose products in any solver would overflow.
    """
    if _has_bool(value):
        raise InputError(field, value, "must be a real matrix of numbers (true/false found)")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, value, "must be a real matrix of numbers") from None
    if arr.ndim != 2:
        raise InputError(field, value, f"must be a 2-D matrix, not {arr.ndim}-D")
    if arr.size == 0:
        raise InputError(field, value, "must not be empty")
    if not np.all(np.isfinite(arr)):
        raise InputError(field, value, "has NaN or infinite entries")
    if np.abs(arr).max() > MAX_ENTRY:
        raise InputError(
            field,
            value,
            f"has an entry of magnitude {np.abs(arr).max():.3g}, "
            f"beyond {MAX_ENTRY:g}: products of such entries overflow",
        )
    if square and arr.shape[0] != arr.shape[1]:
        raise InputError(field, value, f"must be square, is {arr.shape[0]}x{arr.shape[1]}")
    if rows is not None and arr.shape[0] != rows:
        raise InputError(field, value, f"must have {rows} rows, has {arr.shape[0]}")
    if cols is not None and arr.shape[1] != cols:
        raise InputError(field, value, f"must have {cols} columns, has {arr.shape[1]}")
    arr.setflags(write=False)
    return arr


def check_number(value, field: str, *, positive: bool = False, nonneg: bool = False) -> float:
    """A finite real number (not a bool), or an :class:`InputError` naming ``field``."""
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not np.isfinite(value)
    ):
        raise InputError(field, value, "must be a finite number")
    if positive and value <= 0:
        raise InputError(field, value, "must be positive")
    if nonneg and value < 0:
        raise InputError(field, value, "must not be negative")
    return float(value)


def check_delays(tau, m: int, field: str = "tau") -> np.ndarray:
    """A vector of ``m`` finite non-negative delays, or an :class:`InputError`."""
    try:
        arr = np.array(tau, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(field, tau, "must be a list of numbers") from None
    if arr.size != m:
        raise InputError(field, tau, f"must have one value per delay ({m}), has {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise InputError(field, tau, "has NaN or infinite entries")
    if np.any(arr < 0):
        raise InputError(field, tau, "delays must be non-negative")
    return arr


@dataclass(frozen=True)
class DelaySystem:
    """x'(t) = A0 x(t) + sum_k A[k] x(t - tau_k), real, n states, m delays.

    Parameters
    ----------
    A0 : (n, n) array
        The delay-free part.
    A : sequence of (n, n) arrays
        One matrix per delay.
    names : sequence of str, optional
        A name per delay (for messages and plots); defaults to ``tau1``, ``tau2``, ...
    """

    A0: np.ndarray
    A: tuple
    names: tuple = ()

    def __post_init__(self):
        A0 = as_matrix(self.A0, "A0", square=True)
        n = A0.shape[0]
        if isinstance(self.A, np.ndarray) and self.A.ndim == 2:
            raise InputError("A", self.A, "must be a list of matrices, one per delay")
        try:
            mats = list(self.A)
        except TypeError:
            raise InputError("A", self.A, "must be a list of matrices, one per delay") from None
        if len(mats) == 0:
            raise InputError("A", self.A, "needs at least one delayed matrix")
        mats = tuple(as_matrix(Ak, f"A[{k}]", rows=n, cols=n) for k, Ak in enumerate(mats))
        names = tuple(self.names) if self.names else tuple(f"tau{k + 1}" for k in range(len(mats)))
        if len(names) != len(mats):
            raise InputError("names", self.names, f"must have one name per delay ({len(mats)})")
        object.__setattr__(self, "A0", A0)
        object.__setattr__(self, "A", mats)
        object.__setattr__(self, "names", names)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_feedback(
        cls,
        plant_A=None,
        plant_B=None,
        K=None,
        lines: Sequence[Sequence[int]] = (),
        kind: str = "measurement",
        *,
        plant=None,
        names=(),
    ) -> "DelaySystem":
        """The closed loop of x' = A x + B u with u = -K x, each delay on a set of lines.

        With ``kind="measurement"`` the delay ``k`` sits on the measured states ``lines[k]``
        (columns of K): ``A_k = -B K S_k`` with ``S_k`` selecting those columns. With
        ``kind="actuation"`` it sits on the inputs ``lines[k]`` (rows of K):
        ``A_k = -B R_k K``. Lines attached to no delay stay in ``A0 = A - B K (I - sum S_k)``.
        A python-control ``StateSpace`` may be given as ``plant`` instead of ``plant_A, plant_B``,
        or positionally in their place: ``from_feedback(ss, K, lines, kind)``.
        """
        if plant is None and hasattr(plant_A, "A") and hasattr(plant_A, "B"):
            # from_feedback(statespace, K, lines, ...): the plant given positionally
            if K is not None and not lines:
                lines = K
            plant, K = plant_A, plant_B
            plant_A = plant_B = None
        if plant is not None:
            if not (hasattr(plant, "A") and hasattr(plant, "B")):
                raise InputError("plant", plant, "must be a state-space system with A and B")
            plant_A, plant_B = np.asarray(plant.A), np.asarray(plant.B)
        A = as_matrix(plant_A, "plant.A", square=True)
        n = A.shape[0]
        B = as_matrix(plant_B, "plant.B", rows=n)
        p = B.shape[1]
        Kmat = as_matrix(K, "K", rows=p, cols=n)
        if kind not in ("measurement", "actuation"):
            raise InputError("kind", kind, "must be 'measurement' or 'actuation'")
        size = n if kind == "measurement" else p
        seen: set[int] = set()
        if not isinstance(lines, (list, tuple, np.ndarray)):
            raise InputError("lines", lines, "must be a list of line-index lists, e.g. [[0], [1]]")
        if len(lines) == 0:
            raise InputError("lines", lines, "needs at least one delay line set")
        selectors = []
        for k, group in enumerate(lines):
            try:
                # whole numbers only: a bool or 2.5 is refused, not cut to an index
                if any(isinstance(i, bool) or float(i) != int(i) for i in group):
                    raise ValueError
                idx = [int(i) for i in group]
            except (TypeError, ValueError, OverflowError):
                raise InputError(
                    f"lines[{k}]", group, "must be a list of line indices (whole numbers)"
                ) from None
            if not idx:
                raise InputError(f"lines[{k}]", group, "must name at least one line")
            for i in idx:
                if not 0 <= i < size:
                    raise InputError(f"lines[{k}]", group, f"line index {i} outside 0..{size - 1}")
                if i in seen:
                    raise InputError(f"lines[{k}]", group, f"line {i} is on two delays")
                seen.add(i)
            S = np.zeros((size, size))
            S[idx, idx] = 1.0
            selectors.append(S)
        rest = np.eye(size) - sum(selectors)
        if kind == "measurement":
            mats = [-B @ Kmat @ S for S in selectors]
            A0 = A - B @ Kmat @ rest
        else:
            mats = [-B @ S @ Kmat for S in selectors]
            A0 = A - B @ rest @ Kmat
        return cls(A0, tuple(mats), names)

    # ------------------------------------------------------------------ properties
    @property
    def n(self) -> int:
        """Number of states."""
        return self.A0.shape[0]

    @property
    def m(self) -> int:
        """Number of delays."""
        return len(self.A)

    @property
    def delay_free(self) -> np.ndarray:
        """A0 + sum A_k, the system matrix at zero delay."""
        return self.A0 + sum(self.A)

    def with_fixed(self, k: int, tau: float) -> "DelaySystem":
        """Fold delay ``k`` into A0 when ``tau == 0`` (the only value for which that is exact)."""
        if tau != 0:
            raise InputError("tau", tau, "only a zero delay can be folded into A0")
        mats = tuple(Ak for j, Ak in enumerate(self.A) if j != k)
        names = tuple(nm for j, nm in enumerate(self.names) if j != k)
        return DelaySystem(self.A0 + self.A[k], mats, names)

    def delta(self, s: complex, tau) -> np.ndarray:
        """The characteristic matrix Delta(s) = s I - A0 - sum A_k exp(-s tau_k)."""
        tau = check_delays(tau, self.m)
        D = s * np.eye(self.n) - self.A0
        for Ak, tk in zip(self.A, tau):
            D = D - Ak * np.exp(-s * tk)
        return D

    def scale(self) -> float:
        """A size of the system's terms, used to make residuals relative."""
        return float(np.linalg.norm(self.A0, 2) + sum(np.linalg.norm(Ak, 2) for Ak in self.A))
