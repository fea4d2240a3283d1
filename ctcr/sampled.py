"""The sampled-data loop with its delay buffers: the exact discrete-time closed loop, its spectral
radius and decay rate, certified, and the rate's derivative in the gains.

The loop
    A plant ``x' = A x + B u`` whose input is held over each sample ``[k Ts, (k + 1) Ts)``
    (zero-order hold) runs, at the samples, as ``x[k+1] = Phi x[k] + Gamma u[k]`` with
    ``[[Phi, Gamma], [0, I]] = expm([[A, B], [0, 0]] Ts)`` (Van Loan 1978). The controller
    applies, on each feedback term ``j``, a gain ``K_j`` to the state ``d_j`` whole samples old:

        u[k] = - sum_j K_j x[k - d_j].

    Grouping the terms by their delay, ``H_i = sum_{j: d_j = i} K_j``, its characteristic matrix
    is ``T(z) = z I - Phi + sum_i Gamma H_i z^(-i)`` and its nonzero eigenvalues are the zeros of
    ``det T(z)``. Compared with the continuous delay equation ``x' = (A - B H_0) x - sum_i B H_i
    x(t - i Ts)`` the hold adds, on average, half a sample of delay to every line.

The augmented system (the buffers)
    The buffers of past states make a companion matrix of size ``n (1 + D)``, ``D = max d_j``.
    Only ``p``-vectors need to be stored: the part of each future input already fixed by the
    samples taken, ``r_i[k] = - sum_{d_j >= i} K_j x[k + i - d_j]`` for ``i = 1..D``, obeys
    ``r_i[k] = r_(i+1)[k-1] - H_i x[k]`` and ``u[k] = r_1[k-1] - H_0 x[k]``. The state
    ``(x[k], r_1[k-1], ..., r_D[k-1])`` of size ``n + p D`` has the same nonzero eigenvalues
    (both realise ``det T``); its matrix is sparse (a block shift with one dense block row and
    one dense block column), so the dominant eigenvalues of a long buffer come from ARPACK's
    implicitly restarted Arnoldi iteration (``scipy.sparse.linalg.eigs``, largest magnitude),
    and from a dense eigen-solve up to :data:`DENSE_MAX` states.

Decay rate
    The spectral radius ``rho = max |z|`` bounds every solution by ``C (rho + eps)^k``; the
    decay rate ``ln(rho) / Ts`` (1/s) is the sampled counterpart of the continuous Re s_dom: a
    continuous root ``s`` sampled without the hold is ``z = exp(s Ts)``.

Certification
    The eigen-solvers' answer is checked by a count that shares nothing with them. With
    ``w = 1 / z``, ``W(w) = w^n det T(1/w) = det(I - Phi w + sum_i Gamma H_i w^(i+1))`` is a
    polynomial in ``w`` with ``W(0) = 1``, and the eigenvalues with ``|z| > r`` are exactly its
    zeros inside ``|w| < 1/r``: their number is the winding number of ``W`` on that circle
    (argument principle). The winding number is summed from the phase of ``W`` at samples of the
    circle, at least eight per degree of ``W`` and refined wherever two neighbours differ by more
    than a quarter turn (a zero near the circle), so no turn is missed between samples. Two cuts
    are counted, in the rate: ``sigma_1 + delta`` must enclose no eigenvalue (nothing decays more
    slowly than the reported rate) and a cut below it must enclose exactly the eigenvalues the
    solver lists above it (the listed dominant ones exist); then ``rho`` lies between the cuts.
    Each listed eigenvalue also carries its backward error, the relative residual
    ``sigma_min(T(z)) / (|z| + ||Phi|| + sum ||Gamma H_i|| |z|^-i)``.

Derivative in the gains
    For a simple dominant eigenvalue ``z`` with right and left null vectors ``T(z) v = 0``,
    ``u^H T(z) = 0``, ``dz = - u^H dT v / (u^H T'(z) v)``; ``dT = Gamma dH_i z^(-i)``, so
    ``d z / d H_i[a, b] = - z^(-i) (Gamma^T conj(u))_a v_b / (u^H T'(z) v)`` and the rate
    ``ln|z| / Ts`` moves by ``Re(dz / z) / Ts``.

References
----------
C. F. Van Loan, "Computing integrals involving the matrix exponential", IEEE TAC 23(3), 1978.
K. J. Astrom, B. Wittenmark, "Computer-Controlled Systems", 3rd ed., Prentice Hall, 1997,
chapters 2 (sampling, the zero-order hold) and 2.6 (time delays as shift registers).
R. B. Lehoucq, D. C. Sorensen, C. Yang, "ARPACK Users' Guide", SIAM, 1998.
P. Henrici, "Applied and Computational Complex Analysis", vol. 1, Wiley, 1974, section 4.6
(the argument principle and the winding number of a polynomial).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
import scipy.sparse as sp
from scipy.linalg import expm
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, eigs

from .errors import InputError
from .roots import rightmost_roots
from .system import DelaySystem, as_matrix, check_number

__all__ = [
    "DENSE_MAX",
    "RESIDUAL_TOL",
    "SampledLoop",
    "SampledRoots",
    "SampledStatus",
    "hold_equivalent_roots",
    "sampled_roots",
    "zoh",
]

#: Up to this many augmented states the eigenvalues come from a dense solve (LAPACK's ``geev``:
#: 0.04 s at 100 states and 0.17 s at 300 on one core, against 0.05 s for the shift-invert
#: route at either size, tests/benchmarks/bench_sampled.py); beyond it from the sparse route.
DENSE_MAX = 250

#: A listed eigenvalue counts when its relative residual (module docstring) is below this: the
#: dense solve is backward stable (1e-13 and less measured on the tests' plants), ARPACK stops at
#: machine precision with ``tol = 0``; 1e-8 leaves room for a badly scaled plant.
RESIDUAL_TOL = 1e-8

#: The upper cut lies this far (relative, in the rate, or to ``1 / ((D + 1) Ts)`` for a rate near
#: zero) beyond the dominant rate, the lower cut at least as far below it: a certified rate is
#: known to one part in a thousand or better, below every difference the grading ranks by
#: (percent and more).
CUT_RTOL = 1e-3

#: Phase step (radians) between two samples of the winding count above which the interval is
#: refined: a quarter turn, so that a jump of a full turn cannot hide between two samples.
_PHASE_STEP = 0.5 * math.pi
_MAX_REFINE = 40
_MAX_SAMPLES = 2_000_000


def zoh(A, B, Ts: float):
    """``(Phi, Gamma)``: the exact zero-order-hold discretisation of ``x' = A x + B u`` over
    ``Ts`` (Van Loan's block exponential; the same as ``scipy.signal.cont2discrete`` with
    ``method="zoh"``)."""
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, p = B.shape
    M = np.zeros((n + p, n + p))
    M[:n, :n], M[:n, n:] = A, B
    E = expm(M * Ts)
    return E[:n, :n], E[:n, n:]


class SampledStatus(StrEnum):
    """How far the sampled loop's dominant eigenvalues are trusted (:func:`sampled_roots`)."""

    CERTIFIED = "certified"  # both cuts' counts agree with the listed eigenvalues
    UNCERTIFIED = "uncertified"  # a count disagrees, or a residual is too large
    DEADBEAT = "deadbeat"  # every eigenvalue is zero: the rate is minus infinity


@dataclass(frozen=True)
class SampledRoots:
    """The dominant eigenvalues of a sampled loop and what certifies them.

    ``z`` holds the listed eigenvalues of largest modulus (conjugates both listed), largest
    first; ``rho`` the spectral radius, ``decay_rate = ln(rho) / Ts`` in 1/s (negative: the
    loop decays; to be set beside the continuous Re s_dom), ``residuals`` each eigenvalue's
    relative residual. ``cuts`` are the two radii counted, ``counts`` the number of eigenvalues
    outside each (argument principle), ``method`` ``"dense"`` or ``"arpack"``, ``size`` the
    augmented state's dimension.
    """

    z: np.ndarray
    rho: float
    decay_rate: float
    sample_period: float
    residuals: np.ndarray
    status: SampledStatus
    method: str
    size: int
    cuts: tuple = ()
    counts: tuple = ()
    notes: tuple = field(default_factory=tuple)

    @property
    def certified(self) -> bool:
        return self.status is SampledStatus.CERTIFIED

    @property
    def dominant(self) -> complex:
        """The dominant eigenvalue (upper half-plane member of a pair)."""
        top = self.z[np.abs(self.z) >= self.rho * (1 - 1e-12)]
        return complex(max(top, key=lambda q: q.imag)) if top.size else complex(0.0)

    @property
    def oscillation(self) -> float:
        """The dominant eigenvalue's angular frequency ``|arg z| / Ts`` (rad/s): 0 for a real
        positive eigenvalue, ``pi / Ts`` for a negative one (a sign flip every sample)."""
        return abs(math.atan2(self.dominant.imag, self.dominant.real)) / self.sample_period

    @property
    def time_constant(self) -> float | None:
        """``-1 / decay_rate`` (s) of a decaying loop, None otherwise."""
        return (
            -1.0 / self.decay_rate
            if self.decay_rate < 0 and math.isfinite(self.decay_rate)
            else None
        )

    def to_dict(self) -> dict:
        finite = math.isfinite(self.decay_rate)
        return {
            "rho": self.rho,
            "decay_rate_per_s": self.decay_rate if finite else None,
            "time_constant_s": self.time_constant,
            "oscillation_rad_s": self.oscillation,
            "sample_period_s": self.sample_period,
            "dominant": [self.dominant.real, self.dominant.imag],
            "z": [[float(q.real), float(q.imag)] for q in self.z],
            "residuals": [float(r) for r in self.residuals],
            "certified": self.certified,
            "status": self.status.value,
            "method": self.method,
            "size": self.size,
            "cuts": [float(c) for c in self.cuts],
            "counts": [int(c) for c in self.counts],
            "notes": list(self.notes),
        }


class SampledLoop:
    """``x[k+1] = Phi x[k] + Gamma u[k]``, ``u[k] = - sum_j K_j x[k - d_j]`` (module docstring).

    Parameters
    ----------
    Phi, Gamma : array_like
        The sampled plant (``n x n`` and ``n x p``), e.g. from :func:`zoh`.
    gains : sequence of (K_j, d_j)
        Each feedback term: a ``p x n`` gain and its delay in whole samples (``d_j >= 0``).
        Terms of equal delay add.
    sample_period : float
        ``Ts`` (s), which turns the spectral radius into a rate.
    """

    def __init__(self, Phi, Gamma, gains, sample_period: float):
        self.Phi = as_matrix(Phi, "Phi", square=True)
        n = self.Phi.shape[0]
        self.Gamma = as_matrix(Gamma, "Gamma", rows=n)
        p = self.Gamma.shape[1]
        self.sample_period = check_number(sample_period, "sample_period", positive=True)
        H: dict[int, np.ndarray] = {}
        for j, term in enumerate(gains):
            try:
                K, d = term
            except (TypeError, ValueError):
                raise InputError(f"gains[{j}]", term, "must be a pair (gain, delay in samples)")
            K = as_matrix(K, f"gains[{j}].K", rows=p, cols=n)
            if isinstance(d, bool) or not float(d).is_integer() or d < 0:
                raise InputError(f"gains[{j}].d", d, "must be a whole number of samples >= 0")
            d = int(d)
            H[d] = H.get(d, np.zeros((p, n))) + K
        if not H:
            H[0] = np.zeros((p, n))
        self.delays = tuple(sorted(H))
        self.H = tuple(H[d] for d in self.delays)
        self.n, self.p = n, p
        self.D = max(self.delays)
        self._GH = tuple(self.Gamma @ h for h in self.H)
        self.A = self.B = None  # the continuous plant, when built from one

    @classmethod
    def from_continuous(cls, A, B, sample_period: float, gains) -> SampledLoop:
        """The loop of the continuous plant ``(A, B)`` under a zero-order hold of period
        ``sample_period`` (:func:`zoh`)."""
        Ts = check_number(sample_period, "sample_period", positive=True)
        A = as_matrix(A, "A", square=True)
        B = as_matrix(B, "B", rows=A.shape[0])
        Phi, Gamma = zoh(A, B, Ts)
        loop = cls(Phi, Gamma, gains, Ts)
        loop.A, loop.B = A, B
        return loop

    @property
    def size(self) -> int:
        """Dimension of the augmented state ``(x, r_1, ..., r_D)``: ``n + p D``."""
        return self.n + self.p * self.D

    def _h(self, i: int) -> np.ndarray:
        return self.H[self.delays.index(i)] if i in self.delays else np.zeros((self.p, self.n))

    def matrix(self, sparse: bool = True):
        """The augmented matrix of size :attr:`size` (module docstring), CSR or dense."""
        n, p, D = self.n, self.p, self.D
        rows, cols, vals = [], [], []

        def put(block, r0, c0):
            r, c = np.nonzero(block)
            rows.append(r + r0)
            cols.append(c + c0)
            vals.append(block[r, c])

        put(self.Phi - self.Gamma @ self._h(0), 0, 0)
        if D:
            put(self.Gamma, 0, n)
            for i in self.delays:
                if i:
                    put(-self.H[self.delays.index(i)], n + (i - 1) * p, 0)
            # the shift: r_i[k] takes r_(i+1)[k-1]
            idx = np.arange(p * (D - 1))
            rows.append(n + idx)
            cols.append(n + p + idx)
            vals.append(np.ones(idx.size))
        M = sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(self.size, self.size),
        )
        return M if sparse else M.toarray()

    def companion(self) -> np.ndarray:
        """The state-buffer companion matrix of ``(x[k], x[k-1], ..., x[k-D])`` (dense, size
        ``n (1 + D)``): a second realisation with the same nonzero eigenvalues, for checks on
        small loops."""
        n, D = self.n, self.D
        C = np.zeros((n * (D + 1), n * (D + 1)))
        C[:n, :n] = self.Phi
        for i, gh in zip(self.delays, self._GH):
            C[:n, i * n : (i + 1) * n] -= gh
        for i in range(1, D + 1):
            C[i * n : (i + 1) * n, (i - 1) * n : i * n] = np.eye(n)
        return C

    def characteristic(self, z) -> np.ndarray:
        """``T(z) = z I - Phi + sum_i Gamma H_i z^(-i)`` at each of the points ``z``
        (shape ``z.shape + (n, n)``)."""
        z = np.asarray(z, dtype=complex)
        T = z[..., None, None] * np.eye(self.n) - self.Phi
        for i, gh in zip(self.delays, self._GH):
            T = T + z[..., None, None] ** (-i) * gh
        return T

    def _reversed(self, w) -> np.ndarray:
        """``I - Phi w + sum_i Gamma H_i w^(i+1)``: ``w T(1/w)``, a matrix polynomial in w."""
        w = np.asarray(w, dtype=complex)
        T = np.eye(self.n) - w[..., None, None] * self.Phi
        for i, gh in zip(self.delays, self._GH):
            T = T + w[..., None, None] ** (i + 1) * gh
        return T

    def relative_residual(self, z: complex) -> float:
        """``sigma_min(T(z))`` over the size of ``T``'s terms at ``z`` (a backward error)."""
        z = complex(z)
        if z == 0:
            return math.inf
        s = np.linalg.svd(self.characteristic(np.array(z)), compute_uv=False)[-1]
        scale = abs(z) + np.linalg.norm(self.Phi, 2)
        scale += sum(np.linalg.norm(gh, 2) * abs(z) ** (-i) for i, gh in zip(self.delays, self._GH))
        return float(s / scale)

    def count_outside(self, r: float, hints=None) -> int | None:
        """The number of eigenvalues with ``|z| > r``, by the winding number of ``w^n det T(1/w)``
        on ``|w| = 1/r`` (module docstring); None when the phase cannot be resolved (an
        eigenvalue on the circle to rounding).

        ``hints`` are approximate eigenvalues (any number, any accuracy): around each one near
        the circle the samples are graded down to its distance from it, so that a cluster of
        eigenvalues close to the circle (a short sample period packs the plant's modes within
        ``Ts |s|`` of ``z = 1``) cannot hide its turns between two samples of the uniform grid.
        """
        degree = self.n * (self.D + 1)
        R = 1.0 / float(r)
        m = max(256, 8 * degree)
        h = 2.0 * math.pi / m
        parts = [np.linspace(0.0, 2.0 * math.pi, m + 1)]
        if hints is not None:
            z = np.asarray(hints, dtype=complex).reshape(-1)
            z = z[np.abs(z) > 0]
            w = 1.0 / z
            dist = np.abs(np.abs(w) - R) / R
            near = dist < h
            ladder = 2.0 ** np.arange(-2, 60)
            for phi, dj in zip(np.angle(w[near]) % (2.0 * math.pi), dist[near]):
                off = max(dj, 1e-15) * ladder
                off = off[off < h]
                parts.append(np.clip(np.concatenate([[phi], phi - off, phi + off]), 0, 2 * math.pi))
        theta = np.unique(np.concatenate(parts))
        if theta.size > _MAX_SAMPLES:
            return None
        vals = self._values(R, theta)
        if vals is None:
            return None
        phase, logabs = vals
        for _ in range(_MAX_REFINE):
            step = np.angle(np.exp(1j * np.diff(phase)))
            # refine where the phase turns by more than a quarter or the modulus changes by more
            # than a factor e: the sign of a half turn cannot be read from two such samples
            big = (np.abs(step) > _PHASE_STEP) | (np.abs(np.diff(logabs)) > 1.0)
            if not big.any():
                return int(round(step.sum() / (2.0 * math.pi)))
            mid = 0.5 * (theta[:-1][big] + theta[1:][big])
            if theta.size + mid.size > _MAX_SAMPLES:
                return None
            vm = self._values(R, mid)
            if vm is None:
                return None
            theta = np.concatenate([theta, mid])
            phase = np.concatenate([phase, vm[0]])
            logabs = np.concatenate([logabs, vm[1]])
            order = np.argsort(theta, kind="stable")
            theta, phase, logabs = theta[order], phase[order], logabs[order]
        return None

    def _values(self, R: float, theta: np.ndarray):
        """Phase and log-modulus of ``w^n det T(1/w)`` at ``w = R exp(i theta)``."""
        ph = np.empty(theta.size)
        la = np.empty(theta.size)
        for a in range(0, theta.size, 65536):  # bounded memory: (chunk, n, n) at a time
            w = R * np.exp(1j * theta[a : a + 65536])
            sign, logabs = np.linalg.slogdet(self._reversed(w))
            if not np.all(np.isfinite(logabs)) or np.any(sign == 0):
                return None
            ph[a : a + 65536] = np.angle(sign)
            la[a : a + 65536] = logabs
        return ph, la

    def rate_gradient(self, z: complex, delays=None) -> tuple:
        """``d rate / d H_d`` (``p x n`` each) for each delay ``d`` of ``delays`` (default
        :attr:`delays`), rate ``= ln|z| / Ts`` of the simple eigenvalue ``z`` (module
        docstring). A term's gain ``K_j`` of delay ``d_j`` has the gradient of its delay; a
        delay no term has yet gives the gradient of a gain added there."""
        z = complex(z)
        T = self.characteristic(np.array(z))
        U, _, Vh = np.linalg.svd(T)
        v = Vh[-1].conj()
        u = U[:, -1]
        dT = np.eye(self.n, dtype=complex)
        for i, gh in zip(self.delays, self._GH):
            dT = dT - i * z ** (-i - 1) * gh
        c = u.conj() @ dT @ v
        gu = self.Gamma.T @ u.conj()
        out = []
        for i in self.delays if delays is None else delays:
            dz = -(z ** (-int(i))) * np.outer(gu, v) / c
            out.append(np.real(dz / z) / self.sample_period)
        return tuple(out)


def _group_moduli(z: np.ndarray) -> np.ndarray:
    return np.unique(np.round(np.abs(z), 14))[::-1]


def _dense(loop: SampledLoop) -> np.ndarray:
    return np.linalg.eigvals(loop.matrix(sparse=False))


def _shift_invert(loop: SampledLoop, centres, k: int, seed: int) -> tuple:
    """The eigenvalues nearest each of ``centres`` (complex shift-invert Arnoldi: one sparse LU
    of ``M - centre I`` each), merged, and the notes of any failure."""
    M = loop.matrix(sparse=True).astype(complex).tocsc()
    size = loop.size
    rng = np.random.default_rng(seed)
    found, notes = [], []
    for c in centres:
        v0 = rng.standard_normal(size) + 1j * rng.standard_normal(size)
        try:
            ev = eigs(
                M,
                k=min(k, size - 2),
                sigma=complex(c),
                which="LM",
                v0=v0,
                return_eigenvectors=False,
            )
        except (ArpackNoConvergence, ArpackError, RuntimeError) as exc:
            ev = getattr(exc, "eigenvalues", np.array([]))
            notes.append(
                f"shift-invert at {complex(c):.6g} did not converge ({type(exc).__name__})"
            )
        found.append(np.asarray(ev, dtype=complex))
    ev = np.concatenate(found) if found else np.zeros(0, complex)
    # real matrix: eigenvalues come in conjugate pairs; list both, once each (two centres find
    # the same eigenvalue to ARPACK's accuracy, ~1e-10 relative: 1e-8 merges those, and a
    # merge of two distinct ones can only make the count disagree, never certify wrongly)
    ev = np.concatenate([ev, ev.conj()])
    keep = []
    for q in ev[np.argsort(-np.abs(ev), kind="stable")]:
        if all(abs(q - u) > 1e-8 * max(1.0, abs(q)) for u in keep):
            keep.append(q)
    return np.array(keep, dtype=complex), notes


def hold_equivalent_roots(loop: SampledLoop, count: int = 6) -> np.ndarray:
    """Approximations of the loop's dominant eigenvalues, in s (1/s): the rightmost roots of
    the continuous delay equation with the hold's half sample added to every line,
    ``x' = A x - sum_i B H_i x(t - (i + 1/2) Ts)``, which the sampled loop follows to
    ``O((Ts |s|)^2)``. Needs the continuous plant (:meth:`SampledLoop.from_continuous`)."""
    if loop.A is None:
        raise InputError("loop", loop, "has no continuous plant (build it with from_continuous)")
    Ts = loop.sample_period
    system = DelaySystem(loop.A, [-loop.B @ h for h in loop.H])
    tau = [(i + 0.5) * Ts for i in loop.delays]
    return np.asarray(rightmost_roots(system, tau, count=count).roots, dtype=complex)


def sampled_roots(
    loop: SampledLoop,
    count: int = 6,
    *,
    guesses=None,
    dense_max: int = DENSE_MAX,
    seed: int = 0,
    certify: bool = True,
) -> SampledRoots:
    """The dominant eigenvalues of ``loop``, certified (module docstring).

    Up to ``dense_max`` augmented states every eigenvalue comes from a dense solve. Beyond, the
    eigenvalues near ``exp(s Ts)`` for each continuous approximation ``s`` in ``guesses``
    (default: :func:`hold_equivalent_roots`, for a loop built from a continuous plant) come from
    a complex shift-invert Arnoldi iteration on the sparse augmented matrix; the count then
    says whether any was missed (a largest-magnitude iteration without such a centre converges
    very slowly: a long buffer packs hundreds of eigenvalues within a percent of the radius).
    ``count`` eigenvalues of largest modulus are listed (one more when a conjugate pair
    straddles the count); ``seed`` seeds ARPACK's start vectors. Without ``certify`` the
    counts are skipped (a descent's inner evaluations; status ``uncertified``, note saying so).
    """
    size = loop.size
    Ts = loop.sample_period
    notes = []
    if size <= dense_max or (guesses is None and loop.A is None):
        # (a loop given by Phi and Gamma alone has no delay equation to take centres from)
        method, ev = "dense", _dense(loop)
    else:
        method = "arpack"
        if guesses is None:
            guesses = hold_equivalent_roots(loop, count)
        g = np.asarray(guesses, dtype=complex).reshape(-1)
        g = g[np.argsort(-g.real, kind="stable")]
        upper = [q for q in g if q.imag >= 0][:3] or list(g[:1])
        ev, more = _shift_invert(loop, np.exp(np.array(upper) * Ts), max(count + 2, 8), seed)
        notes += more
    ev = np.asarray(ev, dtype=complex)
    ev = ev[np.argsort(-np.abs(ev), kind="stable")]
    if ev.size == 0 or abs(ev[0]) == 0.0:
        return SampledRoots(
            np.zeros(0, complex),
            0.0,
            -math.inf,
            Ts,
            np.zeros(0),
            SampledStatus.DEADBEAT,
            method,
            size,
            notes=tuple(notes) + ("every listed eigenvalue is zero",),
        )
    take = min(count, ev.size)
    # a conjugate pair straddling the count is kept whole
    while take < ev.size and abs(abs(ev[take]) - abs(ev[take - 1])) <= 1e-10 * abs(ev[0]):
        take += 1
    z = ev[:take]
    res = np.array([loop.relative_residual(q) for q in z])
    rho = float(abs(z[0]))
    rate = math.log(rho) / Ts
    status = SampledStatus.CERTIFIED
    if np.any(res > RESIDUAL_TOL):
        status = SampledStatus.UNCERTIFIED
        notes.append(f"largest relative residual {res.max():.2g} above {RESIDUAL_TOL:g}")
    if not certify:
        notes.append("not counted (certify=False)")
        return SampledRoots(
            z, rho, rate, Ts, res, SampledStatus.UNCERTIFIED, method, size, notes=tuple(notes)
        )
    # the cuts' distance in the rate: relative to the rate, or to the rate scale of the longest
    # buffer, 1 / ((D + 1) Ts), for a rate near zero (which no relative distance resolves)
    delta = CUT_RTOL * max(abs(rate), 1.0 / ((loop.D + 1) * Ts))
    hi = math.exp((rate + delta) * Ts)
    n_hi = loop.count_outside(hi, hints=ev)
    cuts, counts = [hi], [n_hi if n_hi is not None else -1]
    if n_hi != 0:
        status = SampledStatus.UNCERTIFIED
        notes.append(f"{n_hi} eigenvalue(s) counted beyond |z| = {hi:.12g}, none expected")
    else:
        # the lower cut: just below the dominant rate, else in a gap of the listed moduli
        mods = _group_moduli(z)
        lows = [math.exp((rate - delta) * Ts)]
        lows += [0.5 * (a + b) for a, b in zip(mods[:-1], mods[1:])][:3]
        agreed = False
        for lo in lows:
            if lo >= rho or lo <= 0:
                continue
            listed = int(np.sum(np.abs(ev) > lo))
            if method == "arpack" and listed == ev.size:
                continue  # the cut passes below every eigenvalue the iteration returned
            n_lo = loop.count_outside(lo, hints=ev)
            if n_lo == listed:
                cuts.append(lo)
                counts.append(n_lo)
                agreed = True
                break
        if not agreed:
            status = SampledStatus.UNCERTIFIED
            notes.append("no cut below the dominant eigenvalues counts the eigenvalues listed")
    return SampledRoots(
        z, rho, rate, Ts, res, status, method, size, tuple(cuts), tuple(counts), tuple(notes)
    )
