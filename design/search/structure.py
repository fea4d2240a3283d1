"""The structure of a gain: which entries of K are free, and the box they may move in.

Every search over structured gains (area, abscissa, joint, front) takes its free entries and
bounds from here, and one rule gives the default box where a problem file gives none: entry
(i, j) may move by ``spread * max(|K0_ij|, sqrt(r_i c_j))`` either way, with ``r_i`` and ``c_j``
the largest magnitudes in row i and column j of the start gain K0. An entry's own size sets its
box when it is large; the geometric mean of the largest entries of its row and column (the
input it drives, the state it reads) gives a zero or small entry room of the same order, in the
gain's units; the box scales with the gain (K -> c K scales every half-width by |c|), and with
``spread >= 1`` every entry may change sign.

When a problem names no entries, the free entries are the nonzero entries of K0 (all of them
when K0 is zero): the structure the given gain already has.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctcr.errors import InputError
from ctcr.system import check_number

__all__ = [
    "DEFAULT_SPREAD",
    "GainStructure",
    "check_entries",
    "normalise_structure",
    "default_bounds",
    "parse_bounds",
    "parse_entries",
    "with_entries",
]

#: Default relative half-width of the box around the start gain (``spread``): 2, so that every
#: entry may change sign and grow threefold.
DEFAULT_SPREAD = 2.0


def with_entries(K, entries, values) -> np.ndarray:
    """A copy of ``K`` with ``entries`` set to ``values``."""
    K = np.array(K, dtype=float)
    for (i, j), v in zip(entries, values):
        K[i, j] = v
    return K


def default_bounds(K0, entries, spread: float = DEFAULT_SPREAD):
    """(lo, hi, w): the default box ``k0 -+ w``, ``w = spread * max(|k0|, sqrt(r_i c_j))``
    (module docstring). InputError (``design.search.bounds``) when an entry's row and column
    of K0 are both zero: no scale to take a box from."""
    K0 = np.asarray(K0, float)
    spread = check_number(spread, "design.search.spread", positive=True)
    r, c = np.abs(K0).max(axis=1), np.abs(K0).max(axis=0)
    k0 = np.array([K0[i, j] for i, j in entries], float)
    sc = np.array([np.sqrt(r[i] * c[j]) for i, j in entries], float)
    w = spread * np.maximum(np.abs(k0), sc)
    if np.any(w <= 0):
        bad = [list(e) for e, x in zip(entries, w) if x <= 0]
        raise InputError(
            "design.search.bounds",
            None,
            f"no default bounds for entries {bad}: their row and column of K are zero; give bounds",
        )
    return k0 - w, k0 + w, w


@dataclass(frozen=True)
class GainStructure:
    """Free entries of K and their box, resolved against a start gain.

    ``lo``, ``hi`` are the bounds of the free entries, ``w`` their scale (the half-width of the
    box: the unit of trust regions and of the front's ball), ``source`` ``"user"`` or
    ``"default"``.
    """

    entries: tuple
    lo: np.ndarray
    hi: np.ndarray
    w: np.ndarray
    source: str

    @classmethod
    def resolve(cls, K0, entries=(), bounds=(), spread: float = DEFAULT_SPREAD):
        """The structure of ``entries`` (default: the nonzero entries of K0) with ``bounds``
        (default: :func:`default_bounds` with ``spread``)."""
        K0 = np.asarray(K0, float)
        entries = tuple(tuple(int(x) for x in e) for e in entries) or default_entries(K0)
        if bounds:
            lo, hi = (np.array(v, float) for v in zip(*bounds))
            return cls(entries, lo, hi, np.maximum(0.5 * (hi - lo), 1e-12), "user")
        lo, hi, w = default_bounds(K0, entries, spread)
        return cls(entries, lo, hi, w, "default")

    @property
    def bounds(self) -> tuple:
        """((lo, hi), ...) per free entry."""
        return tuple(zip(self.lo.tolist(), self.hi.tolist()))

    def values(self, K) -> np.ndarray:
        """The free entries of ``K``."""
        K = np.asarray(K, float)
        return np.array([K[i, j] for i, j in self.entries], float)

    def gain(self, K0, values) -> np.ndarray:
        """``K0`` with the free entries set to ``values``."""
        return with_entries(K0, self.entries, values)

    def to_dict(self) -> dict:
        return {
            "entries": [list(e) for e in self.entries],
            "bounds": [list(b) for b in self.bounds],
            "bounds_source": self.source,
        }


def default_entries(K0) -> tuple:
    """The nonzero entries of ``K0`` (all entries when it is zero), row by row."""
    K0 = np.asarray(K0, float)
    nz = tuple((int(i), int(j)) for i, j in zip(*np.nonzero(K0)))
    return nz or tuple((i, j) for i in range(K0.shape[0]) for j in range(K0.shape[1]))


def parse_entries(value, shape, field: str = "design.search.entries") -> tuple:
    """``[[row, col], ...]`` inside a K of ``shape``, each once; () for None."""
    if value is None:
        return ()
    p, n = shape
    if not isinstance(value, (list, tuple)) or not value:
        raise InputError(field, value, "must list [row, col] pairs of K")
    out = []
    for q, e in enumerate(value):
        if (
            not isinstance(e, (list, tuple))
            or len(e) != 2
            or not all(isinstance(i, (int, np.integer)) and not isinstance(i, bool) for i in e)
            or not (0 <= e[0] < p and 0 <= e[1] < n)
        ):
            raise InputError(
                f"{field}[{q}]", e, f"each entry must be [row, col] inside K ({p}x{n})"
            )
        out.append((int(e[0]), int(e[1])))
    if len(set(out)) != len(out):
        raise InputError(field, value, "lists an entry twice")
    return tuple(out)


def parse_bounds(value, count: int | None, field: str = "design.search.bounds") -> tuple:
    """``[[min, max], ...]``, one per entry (``count`` of them when known); () for None."""
    if value is None or (isinstance(value, (list, tuple)) and len(value) == 0 and count is None):
        return ()
    if not isinstance(value, (list, tuple)) or (count is not None and len(value) != count):
        raise InputError(field, value, "must give one [min, max] per entry")
    out = []
    for i, b in enumerate(value):
        if not isinstance(b, (list, tuple)) or len(b) != 2:
            raise InputError(f"{field}[{i}]", b, "must be [min, max]")
        lo = check_number(b[0], f"{field}[{i}]")
        hi = check_number(b[1], f"{field}[{i}]")
        if lo > hi:
            raise InputError(f"{field}[{i}]", b, "min is above max")
        out.append((lo, hi))
    return tuple(out)


def normalise_structure(s) -> None:
    """Check and normalise the ``entries``, ``bounds`` and ``spread`` of a structured search
    (the entries' range against K is checked with the problem: :func:`check_entries`)."""
    ent = parse_entries(s.entries or None, (10**9, 10**9)) if s.entries else ()
    object.__setattr__(s, "entries", ent)
    b = parse_bounds(s.bounds or None, len(ent) if ent else None) if s.bounds else ()
    if b and not ent:
        raise InputError("design.search.bounds", list(s.bounds), "needs the entries they bound")
    object.__setattr__(s, "bounds", b)
    object.__setattr__(s, "spread", check_number(s.spread, "design.search.spread", positive=True))


def check_entries(s, problem) -> None:
    """The entries lie inside the problem's K."""
    if problem.K0 is None:
        raise InputError("controller.K", None, f"a {s.kind} search needs a gain K in the problem")
    if s.entries:
        parse_entries([list(e) for e in s.entries], problem.K0.shape)
