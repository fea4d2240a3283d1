"""What an analysis will cost before it runs: memory and time of maps and rightmost roots.

The estimates follow the sizes of the dense eigenproblems each method solves, and the number of
delay-plane pieces a map has to build:

- rightmost roots (:mod:`ctcr.roots`): the collocation matrix of the generator has n (N + 1) rows,
  N growing by a factor 1.5 from 16 to ``max(40, 1600 // n)``; one dense real eigenproblem per
  size (Breda, Maset & Vermiglio 2005).
- the kernel of a two-delay map (:mod:`ctcr.kernel`): about 2 x 96 line eigenproblems of size
  2 n r (rank-r delayed matrix, :mod:`ctcr.pencil`) or of size 2 n^2 (Kronecker route, a complex
  generalised problem; Ergenc, Olgac & Fazelinia 2007); one such problem for one delay.
- the offspring and faces of a two-delay map: a kernel curve with frequencies up to omega has
  about prod_k (hi_k omega / 2 pi + 1) copies in the box [0, hi] (Olgac & Sipahi 2002,
  Proposition 1), so the work grows with the box measured in periods of the crossing frequencies,
  the system's own time scale. Before the kernel is traced the frequency is bounded by
  :func:`frequency_bound`; after, it is read from the traced curves (see ``cost_check`` of
  :func:`ctcr.stability_map.stability_map`).

The constants are seconds per flop-equivalent of one core with one BLAS thread, measured with
numpy/OpenBLAS on a shared 2-core machine and rounded up (``tests/benchmarks/bench_resources.py``
prints estimates next to measured numbers). They are estimates: a command-line bound is also
enforced as a hard limit while the work runs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .pencil import line_solver, numerical_rank
from .single import kernel_crossings
from .system import DelaySystem

__all__ = [
    "Cost",
    "Limits",
    "CostError",
    "frequency_bound",
    "roots_cost",
    "roots_cap",
    "collocation_size",
    "kernel_cost",
    "offspring_cost",
    "map_cost",
    "axis_crossings",
    "line_solutions",
]

# s / n^3 of numpy.linalg.eigvals on a real n x n matrix (measured 0.9e-9 .. 1.8e-9 for
# n = 400 .. 1200, one thread), of a complex eigvals (5e-9 .. 7e-9) and of a complex generalised
# scipy.linalg.eig (QZ, 2.0e-8 .. 2.2e-8); rounded up by ~30 % for a loaded machine.
EIG_REAL = 2.0e-9
EIG_COMPLEX = 9.0e-9
QZ_COMPLEX = 2.8e-8
# Fixed cost of a line problem (Newton polish, matching): measured 0.3 ms on 4-state systems.
LINE_OVERHEAD = 5e-4
# One sweep of the kernel trace (ctcr.kernel): 48 lines of each phase, the grid doubled up to
# three times (to 384) while a cell's pairing stays ambiguous.
FIRST_GRID = 48
GRID_DOUBLINGS = 3
# Work on each kernel point a sweep finds (its eigenvalue check, Newton along its line with left
# and right eigenvectors of M, the eigenvectors of crowded cells, their pairing), measured on the
# mass-spring chains of tests/benchmarks/bench_linear_twin.py (chain(n)) by
# ``tests/benchmarks/bench_prices.py --sweep``: the first sweep (96 lines) alone, its CPU time
# less the line problems, over the points it found: 0.36, 0.82, 1.13, 2.44 and 12.3 ms per
# point for n = 10, 14, 20, 30 and 60 states (0.69, 2.04, 3.75, 10.9 and 56.7 s per sweep), i.e.
# 0.27 .. 0.42 ms (n / 10)^2 (a fitted exponent of 1.9: the batched n x n eigenproblems are
# small, so it grows as n^2 rather than n^3 here); 0.45 ms, the largest rounded up. This prices
# those sweeps at 1.1 .. 1.7 x their measured time. (The constant was 1.2 ms while a crowded
# cell's pairing tried every matching, which took 55 s of a 60-state chain's 120 s sweep; with
# the blossom matching the same sweep takes 57 s, and 1.2 ms priced it at 3.4 x.) Checked on
# 200 states: its first sweep, priced 169 s, took 183 s of CPU (202 s wall on a loaded machine).
POINT_SECONDS = 0.45e-3
POINT_EXPONENT = 2.0
# Kernel points per unimodular line solution (several eigenvalues of M on the axis at one
# phase, and the Newton polish's duplicates): measured 1.12, 1.08 and 1.08 on the 10-, 20- and
# 30-state chains (1616 / 1440, 3020 / 2784, 3992 / 3700).
POINTS_PER_SOLUTION = 1.1
# The points are processed as one stack of n x n complex matrices (M, its eigenvectors and
# their inverse): three copies of 16 n^2 bytes per point.
POINT_COPIES = 3
# Lines sampled per direction to count the solutions: at most SAMPLE_LINES, as many as fit in
# SAMPLE_SECONDS (the price of a 200-state map must come within seconds); when not one fits,
# the count is bounded by SOLUTION_SHARE of the line problem's size (measured 0.67, 0.75 and
# 0.72 of 2 n r on the 6-, 10- and 20-state chains).
SAMPLE_LINES = 4
SAMPLE_SECONDS = 2.0
SOLUTION_SHARE = 0.75
# Seconds of offspring building, face polygonisation and two-path counting, per copies^1.7,
# fitted on the paper's case II over the boxes [0, 5]^2 and [0, 10]^2 (77 and 252 copies, 1.3 s
# and 10 s, both 8.2e-4) and case I up to [0, 2]^2 (1.9e-4), rounded up; 1.7 is the measured
# growth (faces grow with the copies, and each face's count walks every segment of a line).
FACE_SECONDS = 1.0e-3
FACE_EXPONENT = 1.7
# Per estimated copy, offspring built and counted without faces (a map for point queries):
# case II over [0, 100]^2, 2.1e4 estimated copies (5292 curve pieces, 3.2e6 vertices), took
# 4.7 s and 500 MB, i.e. 2.3e-4 s and 24 kB each; rounded up.
COPY_SECONDS = 3e-4
COPY_BYTES = 3e4
# Copies above this are never built (3e7 s with faces, 3 GB of vertices without).
MAX_COPIES = 1e5
# Crossings of one delay axis are enumerated one by one, and the count of each interval walks
# them again (ctcr.single): quadratic, measured 1.4 s for ~2000 crossings on case II's axes over
# [0, 1000]^2 (3.5e-7 s each squared), rounded up. Above the cap the list itself is too long
# (a box to 1e308 would never end).
AXIS_SECONDS = 5e-7
MAX_AXIS_CROSSINGS = 1e6
# Bytes per double; the eigen-solvers keep about four matrices of the problem's size (input
# copy, Hessenberg/Schur workspace, the pencil's second matrix, the output): factor 4.
F8, C16, COPIES = 8, 16, 4
# Python, numpy and the loaded modules before any matrix: ~150 MB resident.
BASE_BYTES = 150e6


@dataclass(frozen=True)
class Cost:
    """An estimate: ``seconds`` (least work that can answer), ``seconds_max`` (most),
    ``bytes`` (peak), and ``what`` dominates it."""

    seconds: float
    bytes: float
    what: str
    seconds_max: float | None = None

    def __add__(self, other: "Cost") -> "Cost":
        big = self if self.seconds >= other.seconds else other
        smax = (self.seconds_max or self.seconds) + (other.seconds_max or other.seconds)
        return Cost(self.seconds + other.seconds, max(self.bytes, other.bytes), big.what, smax)

    def describe(self) -> str:
        """ "~T and ~B (what)", with "(up to T_max)" when the most work is over 3 x the least."""
        most = self.seconds_max
        upto = f" (up to {_secs(most)})" if most is not None and most > 3 * self.seconds else ""
        return f"~{_secs(self.seconds)}{upto} and ~{_bytes(self.bytes)} ({self.what})"


@dataclass(frozen=True)
class Limits:
    """Bounds on one piece of work: ``seconds`` and ``bytes`` (None: no bound)."""

    seconds: float | None = None
    bytes: float | None = None

    def fits(self, cost: Cost) -> bool:
        return (self.seconds is None or cost.seconds <= self.seconds) and (
            self.bytes is None or cost.bytes <= self.bytes
        )

    def check(self, cost: Cost, field: str, value, advice: str) -> Cost:
        """``cost`` if it fits, else a :class:`CostError` naming ``field`` and what to change."""
        if self.fits(cost):
            return cost
        over = []
        if self.seconds is not None and cost.seconds > self.seconds:
            over.append(f"the time bound {_secs(self.seconds)}")
        if self.bytes is not None and cost.bytes > self.bytes:
            over.append(f"the memory bound {_bytes(self.bytes)}")
        raise CostError(
            field,
            value,
            f"would need {cost.describe()}, beyond {' and '.join(over)}; {advice}",
            cost,
        )


class CostError(InputError):
    """Work refused before it starts because its estimate exceeds the bounds."""

    def __init__(self, field: str, value, reason: str, cost: Cost):
        super().__init__(field, value, reason)
        self.cost = cost


def _secs(s: float) -> str:
    if not np.isfinite(s):
        return "forever"
    if s < 60:
        return f"{s:.3g} s"
    if s < 7200:
        return f"{s / 60:.3g} min"
    return f"{s / 3600:.3g} h"


def _bytes(b: float) -> str:
    if not np.isfinite(b):
        return "unbounded memory"
    for unit, k in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if b >= k:
            return f"{b / k:.3g} {unit}"
    return f"{b / 1e3:.3g} kB"


def frequency_bound(system: DelaySystem) -> float:
    """Largest |omega| at which a root can sit on the axis, i omega, for any delays.

    A root i omega needs sigma_min(i omega I - A0) <= gamma = sum_k ||A_k||_2; the frequencies
    where equality holds are the imaginary eigenvalues of the Hamiltonian
    [[A0, -gamma I], [gamma I, -A0^T]] (Byers 1988; as in
    :func:`ctcr.pencil.no_crossing_certificate`), and sigma_min grows without bound with
    |omega|, so the largest of them bounds every crossing frequency (0 when there is none).
    With no delayed term it is ||A0||, a bound on every root.
    """
    A0 = np.asarray(system.A0, float)
    n = A0.shape[0]
    gamma = float(sum(np.linalg.norm(Ak, 2) for Ak in system.A))
    fallback = float(np.linalg.norm(A0, 2)) + gamma
    if gamma == 0:
        return fallback
    eye = np.eye(n)
    H = np.block([[A0, -gamma * eye], [gamma * eye, -A0.T]])
    lam = np.linalg.eigvals(H)
    # 1e-6 relative: the tolerance of ctcr.pencil.UNIMODULAR_TOL for the same eigenproblem
    on = lam[np.abs(lam.real) <= 1e-6 * np.linalg.norm(H, 2)]
    return float(np.max(np.abs(on.imag))) * (1 + 1e-6) if on.size else 0.0


def collocation_size(omega: float, tau_max: float) -> float:
    """Chebyshev size N that resolves roots of frequency up to ``omega`` at delay ``tau_max``.

    The generator acts on functions on [-tau_max, 0]; a root s = i omega contributes
    exp(i omega theta), omega tau_max / (2 pi) wavelengths, and Chebyshev collocation needs about
    pi nodes per wavelength (Trefethen, Spectral Methods in MATLAB, 2000, ch. 2), so
    N ~ omega tau_max / 2.
    """
    with np.errstate(over="ignore", invalid="ignore"):
        return float(max(16.0, 0.5 * omega * tau_max))


def roots_cap(n: int) -> int:
    """The cap on N of :func:`ctcr.roots.rightmost_roots` for n states."""
    return max(40, 1600 // n)


def _roots_rows(n: int, N_max: int | None = None):
    N_max = roots_cap(n) if N_max is None else N_max
    sizes, N = [], 16
    while True:
        sizes.append(min(N, N_max))
        if N >= N_max:
            break
        N = int(np.ceil(1.5 * N))
    return [n * (s + 1) for s in sizes]


def roots_cost(n: int, calls: int = 1) -> Cost:
    """Rightmost roots at one point of an n-state system (:func:`ctcr.roots.rightmost_roots`).

    ``seconds`` is the least work that can settle (two sizes, N = 16 and 24), ``seconds_max``
    the growth to the cap; ``calls`` repeats it (:func:`ctcr.roots.rhp_roots` doubles the
    count of roots asked for until the cut is left of the axis).
    """
    rows = _roots_rows(n)
    t = [EIG_REAL * r**3 for r in rows]
    return Cost(
        sum(t[:2]) * calls,
        BASE_BYTES + COPIES * F8 * rows[-1] ** 2,
        f"collocation eigenproblems of up to {rows[-1]} rows",
        sum(t) * calls,
    )


def _line_size(A: np.ndarray) -> tuple:
    n = A.shape[0]
    r = numerical_rank(A)
    return (2 * n * max(r, 1), "low-rank") if r < n else (2 * n * n, "Kronecker")


def _line_problem(system: DelaySystem) -> tuple:
    """(seconds, bytes, size, route) of one line eigenproblem of the kernel or the crossings."""
    sizes = [_line_size(np.asarray(Ak, float)) for Ak in system.A]
    d, route = max(sizes)
    if route == "Kronecker":  # complex generalised (QZ) on a 2 n^2 pencil
        per, mem = QZ_COMPLEX * d**3, 2 * COPIES * C16 * d**2
    else:  # complex standard eigenproblem of size 2 n r
        per, mem = EIG_COMPLEX * d**3, COPIES * C16 * d**2
    return per + LINE_OVERHEAD, mem, d, route


_SOLUTIONS: dict = {}


def line_solutions(system: DelaySystem) -> tuple:
    """(mean kernel points on one sweep line of a two-delay kernel, how it was found).

    Sampled: the line eigenproblems of :mod:`ctcr.pencil` solved on up to :data:`SAMPLE_LINES`
    lines of each direction (as :mod:`ctcr.kernel` sweeps them), as many as take
    :data:`SAMPLE_SECONDS` together; when not even one of each fits, bounded by
    :data:`SOLUTION_SHARE` of the line problem's size. The sample is kept for the system (the
    map is priced before and after its kernel).
    """
    A0 = np.asarray(system.A0, float)
    A1, A2 = (np.asarray(Ak, float) for Ak in system.A)
    key = (A0.tobytes(), A1.tobytes(), A2.tobytes(), A0.shape)
    if key in _SOLUTIONS:
        return _SOLUTIONS[key]
    per, _, d, _ = _line_problem(system)
    k = min(SAMPLE_LINES, int(SAMPLE_SECONDS / (2 * per)))
    if k < 1:
        got = (SOLUTION_SHARE * d, f"bounded by {SOLUTION_SHARE:g} of the line problem's size")
    else:
        phases = 2 * np.pi * (np.arange(k) + 0.1234567) / k
        counts = []
        for fixed, free in ((A1, A2), (A2, A1)):
            solve = line_solver(free)
            counts += [len(solve(A0 + fixed * np.exp(-1j * v))) for v in phases]
        got = (float(np.mean(counts)), f"sampled on {len(counts)} lines")
    if len(_SOLUTIONS) > 64:
        _SOLUTIONS.clear()
    _SOLUTIONS[key] = got
    return got


def kernel_cost(system: DelaySystem) -> Cost:
    """The kernel (two delays) or the crossings (one delay).

    One delay: one line eigenproblem. Two delays: the line eigenproblems of the first sweep
    (:data:`FIRST_GRID` lines of each phase) and the work on every kernel point they find
    (:data:`POINT_SECONDS`; the points per line from :func:`line_solutions`). ``seconds`` is one
    sweep; ``seconds_max`` the grid doubled to its cap (:data:`GRID_DOUBLINGS` times), which
    :mod:`ctcr.kernel` does while a cell's pairing is ambiguous.
    """
    per, mem, d, route = _line_problem(system)
    if system.m != 2:
        return Cost(per, BASE_BYTES + mem, f"1 {route} line eigenproblem of size {d}")
    n = system.A0.shape[0]
    lines = 2 * FIRST_GRID
    solutions, how = line_solutions(system)
    points = POINTS_PER_SOLUTION * lines * solutions
    point = POINT_SECONDS * (n / 10.0) ** POINT_EXPONENT
    sweep = lines * per + points * point
    grow = sum(2**k for k in range(GRID_DOUBLINGS + 1))
    return Cost(
        sweep,
        BASE_BYTES + max(mem, POINT_COPIES * C16 * n * n * points),
        f"{lines} {route} line eigenproblems of size {d} and ~{points:.3g} kernel points of "
        f"{n} states ({solutions:.3g} per line, {how})",
        sweep * grow,
    )


def axis_crossings(system: DelaySystem, hi, omega=None) -> tuple:
    """(crossings enumerated along the delay axes of the box [0, hi], their top frequency).

    Exact (from the one-delay kernels, :func:`ctcr.single.kernel_crossings`: each kernel
    crossing (nu, omega) repeats every 2 pi / omega) when their eigenproblems take under a
    second (the top frequency is then exact, else None); else bounded with n branches at the
    frequency bound ``omega``.
    """
    hi = np.asarray(hi, float)
    n = system.A0.shape[0]
    with np.errstate(over="ignore", invalid="ignore"):
        if _line_problem(system)[0] * system.m < 1.0:
            total, top = 0.0, 0.0
            for k in range(system.m):
                rest = system.A0 + sum(A for j, A in enumerate(system.A) if j != k)
                for kc in kernel_crossings(rest, system.A[k], system.scale()):
                    w = kc.omega
                    total += hi[k] * w / (2 * np.pi) + 1
                    top = max(top, w)
            return float(total), top
        omega = frequency_bound(system) if omega is None else omega
        return float(sum(n * (h * omega / (2 * np.pi) + 1) for h in hi)), None


def offspring_cost(omegas, hi, faces: bool = True) -> Cost:
    """Offspring (and faces) of a two-delay map over [0, hi] from the kernel curves' frequencies.

    ``omegas``: the largest omega of each kernel curve (omega > 0 curves only). Without
    ``faces`` (a map for point queries only) the work is linear in the copies.
    """
    hi = np.asarray(hi, float)
    with np.errstate(over="ignore", invalid="ignore"):
        copies = float(sum(np.prod(hi * w / (2 * np.pi) + 1) for w in omegas))
    if not copies <= MAX_COPIES:
        secs = np.inf
    elif faces:
        secs = FACE_SECONDS * copies**FACE_EXPONENT
    else:
        secs = COPY_SECONDS * copies
    return Cost(secs, BASE_BYTES + COPY_BYTES * copies, f"~{copies:.3g} curve copies in the box")


def map_cost(system: DelaySystem, hi, omegas=None, faces: bool = True) -> Cost:
    """The whole map over [0, hi]: kernel, axis crossings, offspring and faces.

    Without ``omegas`` (the largest frequency of each traced kernel curve) the work before the
    kernel is counted (the kernel itself and the axis crossings), and the offspring of one
    kernel curve through the fastest axis crossing, a lower estimate. When the axis crossings
    are not computed their number is bounded with :func:`frequency_bound`. The bound can exceed
    the true crossing frequencies many times (98 against 6.6 rad/s on the paper's case II), too
    loose to price the offspring, which are priced after the kernel is traced.
    """
    hi = np.asarray(hi, float)
    c = kernel_cost(system)
    wb = frequency_bound(system)
    nax, top = axis_crossings(system, hi, wb)
    c = c + Cost(
        AXIS_SECONDS * nax**2 if nax <= MAX_AXIS_CROSSINGS else np.inf,
        BASE_BYTES + 200 * nax,
        f"~{nax:.3g} crossings along the delay axes",
    )
    if system.m == 2 and omegas is not None:
        c = c + offspring_cost(omegas, hi, faces)
    elif system.m == 2 and top:
        # a kernel curve passes through each axis crossing: its copies are a lower estimate
        c = c + offspring_cost([top], hi, faces)
    return c


def map_check(system: DelaySystem, box, field: str, limits: Limits):
    """Refuse at once a map over ``box`` beyond ``limits``; a ``cost_check`` for the rest.

    The work before the kernel (kernel line problems, axis crossings) is priced now; the
    returned callable prices the offspring and faces from the traced kernel
    (``stability_map(..., cost_check=...)``) and raises :class:`CostError` naming ``field``.
    """
    hi = np.array([float(b[1]) for b in box])
    advice = (
        f"a smaller {field}, fewer states or delayed matrices of low rank, or a larger "
        f"time or memory bound"
    )
    limits.check(kernel_cost(system), field, box, advice)  # alone first: it is the quicker
    limits.check(map_cost(system, hi), field, box, advice)

    def check(omegas, box_hi):
        w = max(omegas, default=0.0)
        per = f"; one period of the fastest crossing is {2 * np.pi / w:.3g} s" if w > 0 else ""
        limits.check(map_cost(system, box_hi, omegas), field, box, advice + per)

    return check
