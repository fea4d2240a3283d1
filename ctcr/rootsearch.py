"""The eigenvalues of the collocated generator that the rightmost roots need.

Used by :func:`ctcr.roots.rightmost_roots`: for a small collocation matrix all its eigenvalues
(LAPACK), else a search by shift-invert and Cayley Arnoldi on the structured operator of
:mod:`ctcr.krylov` (:class:`RootSearch`), with the dense eigenproblem as the fallback.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse.linalg import ArpackError

from .krylov import ShiftInvert, eigenvalues_right_of, nearest_eigenvalues
from .spectral import generator_matrix

__all__ = [
    "DENSE_FALLBACK_ROWS",
    "DENSE_ROWS",
    "RootSearch",
    "collocation_eigenvalues",
    "distinct_eigenvalues",
]

# The automatic route takes all eigenvalues of the collocation matrix (LAPACK) up to this many
# rows, and shift-invert Arnoldi beyond: on the random plants of
# tests/benchmarks/bench_roots_scaling.py (whole calls, N = 24) 150 rows took 32 ms dense and
# 36 ms by Arnoldi, 200 rows 49 ms and 38 ms; the dense cost grows as rows^3.
DENSE_ROWS = 200
# The dense route stays the fallback when ARPACK fails, up to this size (a few seconds).
DENSE_FALLBACK_ROWS = 2000
# The first shift of the Arnoldi route, times 1 + ||A0||.
FIRST_SHIFT = 0.0137
# Passes per discretisation size (each moves the shift or the line, or doubles k).
MAX_PASSES = 6
# Most eigenvalues one shift-invert pass asks for, and one Cayley pass (whose cost grows fast
# with it: the eigenvalues it must separate crowd near |mu| = 1).
K_MAX = 320
K_MAX_CAYLEY = 64


class RootSearch:
    """Shifts and sizes of the Arnoldi route, kept from one discretisation size to the next.

    Shift-invert passes first: the first shift is :data:`FIRST_SHIFT` (scaled by 1 + ||A0||;
    not 0, where plants with a root at the origin for every delay would make the shifted
    matrix singular). Each pass returns the ``k`` eigenvalues nearest its shift and the radius
    of the disc they fill; the next shift goes half a radius right of the rightmost eigenvalue
    found so far, until the disc reaches a quarter radius right of everything found, or a pass
    whose shift lies right of everything found adds nothing further right. At the next size
    the search starts half a radius right of the previous rightmost roots, and every previous
    root outside the discs covered gets a pass of its own.

    Those discs hug the real axis. Where roots far from it may be rightmost and the argument
    principle cannot be afforded to catch them (``wide``: a stiff plant, see
    :func:`ctcr.roots.count_budget`), or after the count found more roots than the passes
    (:meth:`widen`), Cayley passes follow (:func:`ctcr.krylov.eigenvalues_right_of`): every
    eigenvalue of the discretisation right of a vertical line placed just left of the
    ``count`` + 2 rightmost known, the line moved right when more than ``kc`` lie right of it
    and left when fewer than ``count`` do.
    """

    def __init__(self, count: int, wide: bool = False):
        self.count = count
        self.k = max(2 * count + 10, 20)
        self.kc = max(count + 8, 14)
        self.radius = None
        self.wide = wide
        self.widened = False

    def widen(self) -> None:
        self.k = min(2 * self.k, K_MAX)
        self.kc = min(2 * self.kc, K_MAX_CAYLEY)
        self.wide = self.widened = True

    @staticmethod
    def _retry(fn, *args):
        shift = 0.0
        for attempt in range(3):
            try:
                return fn(args[0], args[1] + shift, *args[2:])
            except np.linalg.LinAlgError:
                # the shift is (to rounding) an eigenvalue of the discretisation: move it
                shift = 1e-6 * (1.0 + abs(args[1])) * (attempt + 1)
        raise np.linalg.LinAlgError("every shift tried was singular")

    def _line(self, ev) -> float:
        x = np.sort(np.asarray(ev).real)[::-1]
        if x.size == 0:
            return 0.0
        xc = float(x[min(self.count, x.size) - 1])
        room = xc - (1.0 + 0.1 * abs(xc))
        # midway below the next two eigenvalues known: the cut (cut_below) lies right of it
        j = min(self.count + 2, x.size - 1)
        if j < self.count or j < 1:
            return room
        return max(room, 0.5 * (float(x[j - 1]) + float(x[j])))

    def eigenvalues(self, A0, mats, taus, N: int, prev) -> np.ndarray:
        op = ShiftInvert(A0, mats, taus, N)
        found, discs = [], []
        if prev is None or self.radius is None:
            sigma = FIRST_SHIFT * (1.0 + float(np.linalg.norm(A0, 2)))
        else:
            sigma = float(np.max(prev.real)) + 0.5 * self.radius
        right = -np.inf
        for _ in range(MAX_PASSES):
            lam, rad = self._retry(nearest_eigenvalues, op, sigma, self.k)
            if lam.size:
                found.append(lam)
                rad = rad if rad > 0 else float(np.max(np.abs(lam - sigma)))
                discs.append((sigma, rad))
                self.radius = rad
            if not found:
                break
            r = float(max(np.max(f.real) for f in found))
            if (r <= right + 1e-9 * (1.0 + abs(r)) and sigma >= r) or (
                sigma + 0.5 * self.radius >= r + 0.25 * self.radius
            ):
                # nothing new further right, or the disc reaches a quarter radius right of
                # everything found (what lies right of it off the axis the count catches)
                break
            right = r
            sigma = r + 0.5 * (self.radius or 1.0)
        if prev is not None:
            for z in prev[prev.imag >= 0]:
                if any(abs(z - c) < 0.8 * rad for c, rad in discs):
                    continue
                z0 = z + 1e-3 * (1.0 + abs(z))
                lam, rad = self._retry(nearest_eigenvalues, op, z0, self.k)
                if lam.size:
                    found.append(lam)
                    discs.append((z, rad if rad > 0 else float(np.max(np.abs(lam - z)))))
        if self.wide and found and (prev is None or self.widened):
            # the global look once (later sizes track the roots it found) or after a miss
            self.widened = False
            found += self._cayley(op, N, taus, np.concatenate(found))
        return distinct_eigenvalues(np.concatenate(found)) if found else np.zeros(0, complex)

    def _cayley(self, op, N, taus, rough) -> list:
        # the Cayley map separates well the eigenvalues within ~width of its pole: a quarter of
        # the disc the collocation resolves (|s| <= N / tau_max), or twice the rough radius
        width = max(1.0, 0.25 * N / float(np.max(taus)), 2.0 * (self.radius or 0.0))
        line = self._line(rough)
        out = []
        for _ in range(MAX_PASSES):
            lam, complete = self._retry(eigenvalues_right_of, op, line, width, self.kc)
            out.append(lam)
            right = lam[lam.real > line]
            if complete:
                if right.size >= self.count:
                    break
                # too few right of the line: just below the count + 2 rightmost found
                line = min(line - 0.05 * (1.0 + abs(line)), self._line(lam))
            elif right.size >= self.count:
                line = max(line, self._line(right))  # too many: move right
                if right.size < self.count + 4:
                    self.kc = min(2 * self.kc, K_MAX_CAYLEY)
            else:
                self.kc = min(2 * self.kc, K_MAX_CAYLEY)
        return out


def distinct_eigenvalues(ev: np.ndarray) -> np.ndarray:
    """``ev`` with copies (the same eigenvalue found from two shifts) merged."""
    ev = ev[np.lexsort((ev.imag, ev.real))]
    if ev.size < 2:
        return ev
    keep = np.ones(ev.size, bool)
    last = ev[0]
    for i in range(1, ev.size):
        if abs(ev[i] - last) <= 1e-10 * (1.0 + abs(last)):
            keep[i] = False
        else:
            last = ev[i]
    return ev[keep]


def collocation_eigenvalues(
    A0, mats, taus, N: int, method: str, search: RootSearch, prev, notes
) -> np.ndarray:
    """Eigenvalues of the collocation matrix at size N: all (dense) or near shifts (Arnoldi)."""
    rows = A0.shape[0] * (N + 1)
    if method == "krylov" or (method == "auto" and rows > DENSE_ROWS):
        try:
            return search.eigenvalues(A0, mats, taus, N, prev)
        except (ArpackError, np.linalg.LinAlgError, ValueError) as exc:
            if rows > DENSE_FALLBACK_ROWS:
                raise
            notes.append(f"N={N}: Arnoldi failed ({type(exc).__name__}); dense eigenvalues")
    return np.linalg.eigvals(generator_matrix(A0, mats, taus, N))
