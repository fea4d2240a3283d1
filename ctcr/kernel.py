"""The kernel of a two-delay system: its curves in the spectral delay space (the building block).

Method (docs/theory.md, section 3; Fazelinia, Sipahi & Olgac, IEEE TAC 52(5), 2007; Ergenc, Olgac &
Fazelinia, SIAM J. Control Optim. 46(1), 2007). The kernel is the set of phases nu = (nu1, nu2)
on the torus [0, 2 pi)^2 at which M(nu) = A0 + A1 exp(-i nu1) + A2 exp(-i nu2) has an eigenvalue
i omega on the imaginary axis, i.e. the zero set of Re lambda(nu) for the eigenvalue branches of
M. It is traced exhaustively, with no grid in the answer:

0. If sigma_min(i omega I - A0) > ||A1|| + ||A2|| at every omega (one Hamiltonian eigenproblem,
   :func:`ctcr.pencil.no_crossing_certificate`), there is no kernel at all and nothing is traced.
1. On N lines nu1 = const and N lines nu2 = const the exact intersections with the kernel come
   from the line eigenproblems of :mod:`ctcr.pencil` (all of them, not a sampled subset: size
   2 n rank(A_k) for a low-rank A_k, 2 n^2 otherwise), each polished by Newton along its line to
   |Re lambda| <= 1e-12 |A|.
2. The lines cut the torus into N x N cells. A curve that enters a cell leaves it, so the points
   on a cell's edges pair up; where a cell holds more than two, they are paired by continuity of
   omega (two branches in one cell have different omega unless M has a double imaginary
   eigenvalue), only points whose eigenvectors of M are close in angle being allowed to pair
   (two branches side by side at nearly equal omega, e.g. nearly equal eigenvalues of A0 with
   A_k = -k I, have the same omega function); N is doubled while a pairing stays ambiguous.
3. Chaining the pairs gives closed curves on the torus (phases unwrapped), which are refined by
   Newton projection wherever a chord would be long in the delay plane.

Both signs of omega are traced, so that every curve is closed; only omega > 0 is used for delays.
"""

from __future__ import annotations

from dataclasses import dataclass

import networkx as nx
import numpy as np

from .pencil import line_solver, no_crossing_certificate
from .torus import branch_data, branch_vectors, chord_reference, m_matrix, project_to_curve

__all__ = ["Kernel", "KernelCurve", "best_matching", "trace_kernel"]

TWO_PI = 2.0 * np.pi
NO_KERNEL_REMARK = (
    "no kernel: sigma_min(i omega I - A0) > ||A1|| + ||A2|| at every frequency, "
    "so no root reaches the imaginary axis"
)
# Grid offsets (in cells) keep the sweep lines off the special phases 0 and pi, where M is real.
_OFFSET = (0.1234567, 0.2654321)


@dataclass(frozen=True)
class KernelCurve:
    """One closed curve of the kernel: unwrapped phases (P, 2), omega (P,), sensitivities (P, 2).

    ``winding`` is the net number of turns (in nu1, nu2) after one lap of the curve; the last
    vertex repeats the first shifted by 2 pi * winding.
    """

    nu: np.ndarray
    omega: np.ndarray
    a: np.ndarray
    winding: tuple


@dataclass(frozen=True)
class Kernel:
    curves: tuple
    grid: int
    ambiguous_cells: int  # cells left ambiguous or odd at the finest grid (both kinds)
    remarks: tuple
    odd_cells: int = 0  # of those, cells with an odd number of points: a curve left unclosed


def _line_points(A0, A1, A2, fixed, values, scale, solver):
    """Kernel points on the lines nu_fixed = values: array rows (u_fixed, nu_other, omega).

    ``solver`` is the :class:`ctcr.pencil.LineSolver` of the free matrix.
    """
    other = 1 - fixed
    Afix = A1 if fixed == 0 else A2
    found_nu, found_lam = [], []
    for v in values:
        C = A0 + Afix * np.exp(-1j * v)
        for z in solver(C):
            nu = np.empty(2)
            nu[fixed] = v
            nu[other] = (-np.angle(z)) % TWO_PI
            lam = np.linalg.eigvals(m_matrix(A0, (A1, A2), nu))
            for lm in lam[np.abs(lam.real) < 1e-6 * scale]:
                found_nu.append(nu)
                found_lam.append(1j * lm.imag)
    if not found_nu:
        return np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2), complex)
    nu = np.array(found_nu)
    target = np.array(found_lam)
    # Newton along the line: only nu_other moves; converged points leave the active set.
    lam = np.empty(len(nu), complex)
    a = np.empty(nu.shape, complex)
    active = np.arange(len(nu))
    for it in range(9):
        la, aa = branch_data(A0, (A1, A2), nu[active], target[active])
        lam[active], a[active] = la, aa
        g = la.real
        done = np.abs(g) <= 1e-13 * scale
        active, g, aa, la = active[~done], g[~done], aa[~done], la[~done]
        if len(active) == 0 or it == 8:
            break
        d = (-1j * aa[:, other]).real
        nu[active, other] += np.where(d != 0, -g / np.where(d != 0, d, 1.0), 0.0)
        target[active] = 1j * la.imag
    ok = np.abs(lam.real) <= 1e-11 * scale
    nu, lam, a = nu[ok], lam[ok], a[ok]
    nu[:, other] %= TWO_PI
    # Duplicates: the same root found twice (double eigenvalue of the pencil at a tangency).
    keep = np.ones(len(nu), bool)
    for i in range(len(nu)):
        if not keep[i]:
            continue
        same = (
            (np.abs(nu[:, fixed] - nu[i, fixed]) < 1e-12)
            & (np.abs(np.angle(np.exp(1j * (nu[:, other] - nu[i, other])))) < 1e-9)
            & (np.abs(lam.imag - lam[i].imag) < 1e-9 * max(1.0, abs(lam[i].imag)))
        )
        same[i] = False
        keep &= ~same | (np.arange(len(nu)) < i)
    return nu[keep], lam[keep].imag, a[keep]


def _min_matching(cost, banned=None):
    """Minimum-cost perfect matching of the points of ``cost``, or None when none is allowed.

    Edmonds' blossom algorithm (:func:`networkx.min_weight_matching`, polynomial: O(n^3) in the
    number of points) on the graph whose edges are the finite entries of ``cost`` above the
    diagonal, less the pair ``banned``. networkx returns a minimum-weight matching among those
    of maximum cardinality, so it is a perfect matching of least cost exactly when its size is
    n / 2; a smaller size means that the allowed pairs admit no perfect matching at all.
    Returns (summed cost, sorted pairs) with the cost summed from ``cost`` itself.
    """
    n = len(cost)
    graph = nx.Graph()
    graph.add_nodes_from(range(n))
    for i in range(n):
        for j in range(i + 1, n):
            if np.isfinite(cost[i][j]) and (i, j) != banned:
                graph.add_edge(i, j, weight=float(cost[i][j]))
    matching = nx.min_weight_matching(graph)
    if 2 * len(matching) != n:
        return None
    pairs = sorted((min(u, v), max(u, v)) for u, v in matching)
    return sum(float(cost[i][j]) for i, j in pairs), pairs


def best_matching(cost):
    """Perfect matching of an even set of points minimising the summed pair ``cost`` (a matrix).

    Pairs of infinite cost are not allowed. Returns (pairs, ambiguous): pairs is None when no
    allowed matching exists; ambiguous when the second-best matching costs less than three
    times the best (plus 1e-12), i.e. the cost does not single out one pairing.

    The best matching comes from the blossom algorithm (:func:`_min_matching`). The
    second-best is the least over the best's n / 2 pairs of the best matching with that pair
    forbidden: a perfect matching other than the best has n / 2 pairs too, so it cannot hold
    every pair of the best (it would be the best), and lacks at least one; it is therefore
    among the matchings searched with that pair forbidden, and their least is the second-best
    cost exactly. n / 2 + 1 polynomial solves in all, where trying every pairing costs
    (n - 1)!! (2 027 025 pairings at n = 16).
    """
    cost = np.asarray(cost, dtype=float)
    found = _min_matching(cost)
    if found is None:
        return None, True
    best, pairs = found
    second = None
    for pair in pairs:
        other = _min_matching(cost, banned=pair)
        if other is not None and (second is None or other[0] < second):
            second = other[0]
    ambiguous = second is not None and second < 3.0 * best + 1e-12
    return pairs, ambiguous


def _omega_cost(omegas, locs):
    """Pair costs by continuity of omega (and, weakly, closeness within the cell)."""
    w = np.asarray(omegas)
    L = np.asarray(locs)
    return np.abs(w[:, None] - w[None, :]) + 1e-3 * np.linalg.norm(L[:, None] - L[None, :], axis=2)


# Two points of one cell are on one eigenvalue branch only if the eigenvectors of M for their
# i omega make an angle below 60 degrees (|cos| >= 1/2). Along a simple branch the eigenvector
# turns by O(cell size x |dv/dnu|), a few degrees in a cell of the sweep grid; eigenvectors of
# different branches are linearly independent (orthogonal when M is normal, e.g. A0 symmetric
# with A_k = -k I). Where a branch turns faster (near a near-collision of two eigenvalues) the
# test may forbid the true pairing: the cell is then ambiguous and the grid is refined.
_SAME_BRANCH_COS = 0.5


def _eigvecs(A0, A, nu, omega):
    """Unit right eigenvectors of M(nu) for the eigenvalue nearest i omega, at each point."""
    lam, V = np.linalg.eig(m_matrix(A0, A, nu))
    k = np.argmin(np.abs(lam - 1j * np.asarray(omega)[:, None]), axis=1)
    v = V[np.arange(len(nu)), :, k]
    return v / np.linalg.norm(v, axis=1)[:, None]


def _trace(A0, A1, A2, N, scale, solvers):
    off1, off2 = _OFFSET
    v1 = TWO_PI * (np.arange(N) + off1) / N
    v2 = TWO_PI * (np.arange(N) + off2) / N
    # Points on lines nu1 = v1[i] (vertical) and nu2 = v2[j] (horizontal).
    nuV, wV, aV = _line_points(A0, A1, A2, 0, v1, scale, solvers[1])
    nuH, wH, aH = _line_points(A0, A1, A2, 1, v2, scale, solvers[0])
    nu_all = np.vstack([nuV, nuH]) if len(nuV) + len(nuH) else np.zeros((0, 2))
    w_all = np.concatenate([wV, wH])
    a_all = np.vstack([aV, aH]) if len(aV) + len(aH) else np.zeros((0, 2), complex)
    # Grid coordinates u in [0, N).
    u = np.empty_like(nu_all)
    u[:, 0] = np.mod(nu_all[:, 0] * N / TWO_PI - off1, N)
    u[:, 1] = np.mod(nu_all[:, 1] * N / TWO_PI - off2, N)
    nV = len(nuV)
    u[:nV, 0] = np.round(u[:nV, 0])
    u[nV:, 1] = np.round(u[nV:, 1])
    u[u >= N - 1e-12] -= N * (np.abs(u[u >= N - 1e-12] - N) < 1e-9)
    cell_members: dict = {}
    for p in range(len(u)):
        if p < nV:
            i = int(u[p, 0]) % N
            r = int(np.floor(u[p, 1])) % N
            local = [
                (((i - 1) % N, r), (1.0, u[p, 1] - np.floor(u[p, 1]))),
                ((i, r), (0.0, u[p, 1] - np.floor(u[p, 1]))),
            ]
        else:
            j = int(u[p, 1]) % N
            c = int(np.floor(u[p, 0])) % N
            local = [
                ((c, (j - 1) % N), (u[p, 0] - np.floor(u[p, 0]), 1.0)),
                ((c, j), (u[p, 0] - np.floor(u[p, 0]), 0.0)),
            ]
        for cell, loc in local:
            cell_members.setdefault(cell, []).append((p, np.array(loc)))
    links = [[] for _ in range(len(u))]  # (other point, displacement in grid units)
    crowded = sorted({p for m in cell_members.values() if len(m) > 2 for p, _ in m})
    vec = np.zeros((len(u), A0.shape[0]), complex)
    if crowded:
        vec[crowded] = _eigvecs(A0, (A1, A2), nu_all[crowded], w_all[crowded])
    ambiguous = 0
    odd = 0
    for cell, members in cell_members.items():
        if len(members) % 2:
            odd += 1
            continue
        if len(members) == 2:
            pairs = [(0, 1)]
        else:
            # Only points of one eigenvalue branch may pair (two branches side by side at
            # nearly equal omega: continuity of omega alone would pair across them); among
            # those pairings, the one with the smoothest omega.
            pts = [p for p, _ in members]
            cost = _omega_cost(w_all[pts], [loc for _, loc in members])
            v = vec[pts]
            cost[np.abs(np.conj(v) @ v.T) < _SAME_BRANCH_COS] = np.inf
            pairs, amb = best_matching(cost)
            if pairs is None:
                pairs, _ = best_matching(_omega_cost(w_all[pts], [loc for _, loc in members]))
            ambiguous += amb
        for i, j in pairs:
            (p, lp), (q, lq) = members[i], members[j]
            links[p].append((q, lq - lp))
            links[q].append((p, lp - lq))
    return nu_all, w_all, a_all, links, ambiguous, odd


def _chain(nu_all, w_all, a_all, links, N):
    """Walk the pairing graph into closed curves with unwrapped phases."""
    used = np.zeros(len(links), bool)
    curves = []
    unit = TWO_PI / N
    for start in range(len(links)):
        if used[start] or len(links[start]) != 2:
            continue
        order, disp = [start], [np.zeros(2)]
        used[start] = True
        prev, cur, pos = None, start, np.zeros(2)
        closed = False
        while True:
            nxt = [(q, d) for q, d in links[cur] if q != prev or len(links[cur]) == 1]
            if prev is None:
                nxt = links[cur][:1]
            if not nxt:
                break
            q, d = nxt[0]
            if q == prev and len(links[cur]) == 2 and links[cur][0][0] == links[cur][1][0]:
                q, d = links[cur][1] if links[cur][0][0] == prev else links[cur][0]
            pos = pos + d * unit
            if q == start:
                order.append(start)
                disp.append(pos)
                closed = True
                break
            if used[q] or len(links[q]) != 2:
                break
            used[q] = True
            order.append(q)
            disp.append(pos)
            prev, cur = cur, q
        if not closed or len(order) < 3:
            continue
        order = np.array(order)
        base = nu_all[start]
        nu = base + np.array(disp)
        wind = np.round((nu[-1] - nu[0]) / TWO_PI).astype(int)
        curves.append((nu, w_all[order], a_all[order], (int(wind[0]), int(wind[1]))))
    return curves


def trace_kernel(A0, A1, A2, grid: int = 48, max_grid: int = 384, method: str = "auto") -> Kernel:
    """All kernel curves of x' = A0 x + A1 x(t - tau1) + A2 x(t - tau2).

    ``grid`` sweep lines per phase to start with, doubled up to ``max_grid`` while a cell's
    pairing is ambiguous or a cell holds an odd number of points (a tangency to a sweep line).
    ``method`` picks the line eigenproblem (:func:`ctcr.pencil.line_solver`): ``"auto"`` by
    the rank of each A_k, or ``"kronecker"`` / ``"lowrank"`` for both.
    """
    A0, A1, A2 = (np.asarray(X, dtype=float) for X in (A0, A1, A2))
    scale = float(np.linalg.norm(A0, 2) + np.linalg.norm(A1, 2) + np.linalg.norm(A2, 2))
    scale = max(scale, 1e-300)
    remarks = []
    solvers = (line_solver(A1, method), line_solver(A2, method))
    if no_crossing_certificate(A0, (A1, A2)):
        return Kernel((), 0, 0, (NO_KERNEL_REMARK,))
    N = grid
    while True:
        nu_all, w_all, a_all, links, amb, odd = _trace(A0, A1, A2, N, scale, solvers)
        if (amb == 0 and odd == 0) or N >= max_grid:
            break
        N *= 2
    if amb or odd:
        remarks.append(f"kernel tracing: {amb} ambiguous and {odd} odd cells remain at grid {N}")
    curves = _chain(nu_all, w_all, a_all, links, N)
    out = []
    for nu, w, a, wind in curves:
        out.append(KernelCurve(nu, w, a, wind))
    return Kernel(tuple(out), N, int(amb + odd), tuple(remarks), int(odd))


def refine(A0, A, curve: KernelCurve, max_step, scale) -> KernelCurve:
    """Insert Newton-projected vertices wherever ``max_step(nu_a, nu_b, w_a, w_b)`` asks.

    ``max_step`` returns, for each segment, how many pieces it should be cut into.
    """
    nu, w, a = curve.nu, curve.omega, curve.a
    pieces = np.maximum(1, np.asarray(max_step(nu[:-1], nu[1:], w[:-1], w[1:]), int))
    if np.all(pieces == 1):
        return curve
    new_nu, new_target, seg_of, new_t = [], [], [], []
    for s in np.nonzero(pieces > 1)[0]:
        t = np.arange(1, pieces[s]) / pieces[s]
        new_nu.append(nu[s] + t[:, None] * (nu[s + 1] - nu[s]))
        new_target.append(1j * (w[s] + t * (w[s + 1] - w[s])))
        seg_of.append(np.full(len(t), s))
        new_t.append(t)
    seg_of = np.concatenate(seg_of)
    # The branch of the chord's ends, kept by eigenvector continuity (ctcr.torus.BRANCH_WINDOW):
    # a curve close to another one must not be refined onto it.
    ends = np.unique(np.concatenate([seg_of, seg_of + 1]))
    vec = np.zeros((len(nu), A0.shape[0]), complex)
    vec[ends] = branch_vectors(A0, A, nu[ends], w[ends])
    ref = chord_reference(vec[seg_of], vec[seg_of + 1], np.concatenate(new_t))
    pn, pl, pa, _ok = project_to_curve(
        A0, A, np.vstack(new_nu), np.concatenate(new_target), scale, ref=ref
    )
    # Keep the projected points (unwrapped: the projection moves them a fraction of a cell).
    all_nu = np.vstack([nu, pn])
    all_w = np.concatenate([w, pl.imag])
    all_a = np.vstack([a, pa])
    key = np.concatenate(
        [
            np.arange(len(nu)).astype(float),
            seg_of
            + np.concatenate(
                [np.arange(1, pieces[s]) / pieces[s] for s in np.nonzero(pieces > 1)[0]]
            ),
        ]
    )
    order = np.argsort(key, kind="stable")
    return KernelCurve(all_nu[order], all_w[order], all_a[order], curve.winding)
