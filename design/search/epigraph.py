"""Certified spectral-abscissa descent at fixed delays: the epigraph NLP over the active roots.

(About 530 lines, above the project's usual 400: the NLP round, its tracking constraints and
the certification loop around it share the tracked roots' state and are one algorithm.)

The spectral abscissa alpha(k) = max Re s over the characteristic roots of
``Delta(s; k) = s I - A0(k) - sum_m A_m(k) exp(-s tau_m)`` is nonsmooth wherever two roots tie
for the rightmost place, which is where its minimisers usually sit (Burke, Lewis & Overton 2005).
A smooth reformulation lifts it: with the tracked roots s_j = sigma_j + i omega_j and their null
vectors v_j as variables::

    min  t + mu ||(k - k_c) / w||^2
    s.t. Delta(s_j; k) v_j = 0,  c_j^H v_j = 1,  sigma_j <= t     (every point, every tracked root)
         |s_j - s_j^0| <= rho_j,  lo <= k <= hi,  |k - k_c| <= Delta_tr w,

a smooth NLP whose active set at a nonsmooth minimiser is exactly the set of tied roots (the
epigraph form of Michiels & Niculescu 2014, ch. 10; Vanbiervliet et al. 2009 smooth the same
max by other means). IPOPT solves it with CasADi's exact derivatives. The NLP sees only the
tracked roots, so it is one model step: :func:`descend` accepts a step only when the certified
rightmost-root engine (:func:`ctcr.roots.rightmost_roots`) confirms the improvement, re-seeds the
roots from the engine every round, tracks more roots when an untracked one overtook, and adapts
the trust radius Delta_tr like any trust-region method.

Tracking bounds (``tracking`` of :func:`descend`) add, per point and reference frequency, the
steady-state error phasor ``E`` as variables with ``M(k) E = F`` (the loop's matrix at the
reference's frequency, affine in k, and the forcing the feed-forward leaves:
:mod:`design.grading.tracking`), and per bound ``measure(E)^2 / bound^2 - 1 <= 0``, a quadratic in
``E``. The NLP's tracking error is thus the exact one, not a model; a round from a gain that
misses a bound makes the bounds elastic (slacks priced in the objective) and a step is accepted
on the certified l1 merit.

The closed-loop matrices are affine in the free entries, ``A_m(k) = A_m(K) + sum_e dk_e G_me``,
with ``G_me`` taken from :meth:`ctcr.system.DelaySystem.from_feedback` (exact: the map is linear),
so measurement and actuation delays are handled alike.

References
----------
J. V. Burke, A. S. Lewis, M. L. Overton, SIAM J. Optim. 15(3), 2005.
W. Michiels, S.-I. Niculescu, Stability, Control, and Computation for Time-Delay Systems, 2nd ed.,
SIAM, 2014, ch. 10.
J. Vanbiervliet, B. Vandereycken, W. Michiels, S. Vandewalle, M. Diehl, SIAM J. Optim. 20(1), 2009.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctcr.roots import rightmost_roots

from design.grading.certify import augmented_roots, certified_abscissa, null_vector
from design.grading.tracking import tracking_setup
from design.search.structure import with_entries

__all__ = ["Descent", "certified_abscissa", "descend", "initial_roots"]

# A step counts as an improvement when the certified abscissa drops by more than this (relative
# to 1 + |alpha|): polished roots are accurate to ~1e-12 relative (ctcr.roots.DUPLICATE_TOL), so
# 1e-9 is three orders above the noise and far below any step worth taking.
IMPROVE_TOL = 1e-9
# The NLP's prediction is trusted when the certified value is within this of it (same reasoning:
# both are polished roots of the same equations when no untracked root interferes).
MODEL_TOL = 1e-7
# The price of a tracking bound's relative violation (of the squared measure) in units of
# 1 + |alpha|: a violation of 1 % costs as much as 0.1 (1 + |alpha|) of abscissa, far above the
# trade-off slope of any bound met with room, so the penalty is exact (its minimisers meet
# the bounds wherever gains that meet them exist nearby).
TRACKING_PRICE = 10.0
# A bound counts as met when the squared measures exceed it by at most this (relative): IPOPT's
# constraint tolerance on the NLP that put the gain there is 1e-10 (ipopt.tol), and the measures
# are recomputed by a dense solve accurate to ~1e-14 relative.
FEASIBLE_TOL = 1e-8


@dataclass(frozen=True)
class Descent:
    """One certified descent: the gain reached and how it got there."""

    K: np.ndarray
    value: float  # certified max over the points of Re s_dom
    start_value: float
    roots: tuple  # RootsResult per point at K
    certified: bool
    rounds: int
    evaluations: int  # certified rightmost-root evaluations (one per point each)
    solves: int  # NLP solves
    status: str  # converged | trust region collapsed | rounds exhausted
    tracked: int
    #: with tracking bounds: per point the frequency-response measures at K
    #: (``{"rms": {state: value}, "peak": {...}}``), and whether K meets every bound
    tracking: tuple = ()
    tracking_feasible: bool = True


def _affine(problem, K, entries):
    base = problem.with_gain(K, 1.0).system
    G0, Gm = [], []
    for i, j in entries:
        E = np.zeros_like(K)
        E[i, j] = 1.0
        s = problem.with_gain(K + E, 1.0).system
        G0.append(s.A0 - base.A0)
        Gm.append([a - b for a, b in zip(s.A, base.A)])
    return base, G0, Gm


def _tracking_terms(ca, model, k, k0, bounds, rho):
    """The tracking bounds of one point in the NLP (module doc): the error phasors ``E_w`` as
    variables with ``M_w(k) E_w = F_w`` (``M`` affine in ``k``, :mod:`design.grading.tracking`,
    so the NLP's error is the exact one), each bound as ``measure^2 / bound^2 - 1 <= 0``. From
    a gain that violates a bound (``rho`` not None) the bound is elastic, ``<= s`` with a slack
    ``s >= 0`` the objective prices at ``rho`` (an exact penalty: the NLP stays solvable); from
    one that meets them it is hard (the round's start is then feasible, and no barrier on a
    slack keeps IPOPT off the bound)."""
    W, n = model.F.shape
    dk = k - ca.DM(k0)
    E0 = model.phasors(k0)
    xs, x0, lbx, ubx, g, lbg, ubg = [], [], [], [], [], [], []
    Er, Ei = [], []
    for q in range(W):
        x, y = ca.SX.sym("er", n), ca.SX.sym("ei", n)
        Mr = ca.DM(model.M0[q].real) + sum(
            dk[e] * ca.DM(model.dM[q, e].real) for e in range(len(k0))
        )
        Mi = ca.DM(model.M0[q].imag) + sum(
            dk[e] * ca.DM(model.dM[q, e].imag) for e in range(len(k0))
        )
        g += [
            ca.mtimes(Mr, x) - ca.mtimes(Mi, y) - ca.DM(model.F[q].real),
            ca.mtimes(Mr, y) + ca.mtimes(Mi, x) - ca.DM(model.F[q].imag),
        ]
        lbg += [0.0] * (2 * n)
        ubg += [0.0] * (2 * n)
        xs += [x, y]
        x0 += [*E0[q].real, *E0[q].imag]
        lbx += [-np.inf] * (2 * n)
        ubx += [np.inf] * (2 * n)
        Er.append(x)
        Ei.append(y)
    slacks, obj = [], 0
    for (what, name), b in bounds.items():
        i = model.index(name)
        if what == "rms":
            v2 = 0
            for a in range(W):
                for c in range(W):
                    xx = Er[a][i] * Er[c][i]
                    yy = Ei[a][i] * Ei[c][i]
                    xy = Er[a][i] * Ei[c][i]
                    yx = Ei[a][i] * Er[c][i]
                    P, Q = model.P[a, c], model.Q[a, c]
                    v2 += 0.5 * (P.real * (xx - yy) - P.imag * (xy + yx))
                    v2 += 0.5 * (Q.real * (xx + yy) - Q.imag * (yx - xy))
        elif W == 1:
            v2 = Er[0][i] ** 2 + Ei[0][i] ** 2
        else:
            v2 = sum(ca.sqrt(Er[a][i] ** 2 + Ei[a][i] ** 2) for a in range(W)) ** 2
        if rho is None:
            g.append(v2 / b**2 - 1.0)
            lbg.append(-np.inf)
            ubg.append(0.0)
            continue
        s = ca.SX.sym("s")
        g.append(v2 / b**2 - 1.0 - s)
        lbg.append(-np.inf)
        ubg.append(0.0)
        slacks.append(len(x0))  # its place in this block of the variables
        xs.append(s)
        x0.append(0.0)
        lbx.append(0.0)
        ubx.append(np.inf)
        obj += rho * s
    return xs, x0, lbx, ubx, g, lbg, ubg, obj, slacks


def _loop_terms(ca, problem, K, entries, dk):
    """The closed loop of ``problem`` around ``K``: (system at K, A0(k), [A_m(k)]) with the
    matrices affine in the free entries' step ``dk`` (CasADi expressions)."""
    base, G0, Gm = _affine(problem, K, entries)
    d = len(entries)
    A0 = ca.DM(base.A0) + sum(dk[e] * ca.DM(G0[e]) for e in range(d))
    Am = [ca.DM(base.A[m]) + sum(dk[e] * ca.DM(Gm[e][m]) for e in range(d)) for m in range(base.m)]
    return base, A0, Am


def _solve_round(
    problem, K, entries, points, seeds, lo, hi, w, kc, mu, ball, tracking=None, models=None
):
    """One epigraph NLP around ``K``; returns (k, t_predicted, ok, roots, slacks):
    ``tracking`` is ``(models, bounds, rho, t_cap)`` (one model per point; ``t_cap`` an upper
    bound on the epigraph variable) or None, ``slacks`` the NLP's elastic slacks of the
    tracking bounds (empty without them). ``models`` (optional) gives each point its own plant
    (a robust design's members; default ``problem`` at every point)."""
    import casadi as ca  # lazy: CasADi's native library, loaded only for the refinement

    d = len(entries)
    k0 = np.array([K[i, j] for i, j in entries])
    k = ca.SX.sym("k", d)
    dk = k - ca.DM(k0)
    loops: dict = {}  # one affine loop per distinct plant
    for mp in models or [problem]:
        if id(mp) not in loops:
            loops[id(mp)] = _loop_terms(ca, mp, K, entries, dk)
    per_point = [loops[id(mp)] for mp in (models or [problem] * len(points))]
    n = per_point[0][0].n
    t = ca.SX.sym("t")
    start = max(float(s.real) for ss in seeds for s in ss)
    xs, x0, lbx, ubx = [k, t], [*k0, start], [*lo, -np.inf], [*hi, np.inf]
    g, lbg, ubg = [], [], []
    for tau, ss, (sysK, A0, Am) in zip(points, seeds, per_point):
        roots = list(ss)
        placed = []
        for jj, s0 in enumerate(roots):
            sig, om = ca.SX.sym("sig"), ca.SX.sym("om")
            a, b = ca.SX.sym("a", n), ca.SX.sym("b", n)
            v0 = null_vector(sysK.delta(s0, tau))
            c = v0 / np.vdot(v0, v0)
            re = sig * a - om * b - ca.mtimes(A0, a)
            im = sig * b + om * a - ca.mtimes(A0, b)
            for M, tm in zip(Am, tau):
                e = ca.exp(-sig * tm)
                cr, ci = e * ca.cos(om * tm), -e * ca.sin(om * tm)
                Ma, Mb = ca.mtimes(M, a), ca.mtimes(M, b)
                re -= cr * Ma - ci * Mb
                im -= cr * Mb + ci * Ma
            nre = ca.dot(ca.DM(c.real), a) + ca.dot(ca.DM(c.imag), b) - 1.0
            nim = ca.dot(ca.DM(c.real), b) - ca.dot(ca.DM(c.imag), a)
            # Locality: half-way to the nearest root not tracked (so the variable cannot jump
            # to it), and at least a quarter of the start separation from every other tracked
            # root (so two variables cannot collapse onto one root; ties are approached
            # geometrically over the rounds).
            untracked = [
                abs(z - s0)
                for z in ss.all
                if min(abs(z - r) for r in [*roots, *np.conj(roots)]) > 0
            ]
            rho = 0.5 * min(untracked) if untracked else 1e3 * (1 + abs(s0))
            g += [re, im, nre, nim, t - sig, (sig - s0.real) ** 2 + (om - s0.imag) ** 2]
            lbg += [0.0] * (2 * n + 2) + [0.0, -np.inf]
            ubg += [0.0] * (2 * n + 2) + [np.inf, rho**2]
            for si, oi, z in placed:
                g.append((sig - si) ** 2 + (om - oi) ** 2)
                lbg.append((0.25 * abs(s0 - z)) ** 2)
                ubg.append(np.inf)
            placed.append((sig, om, s0))
            xs += [sig, om, a, b]
            x0 += [s0.real, s0.imag, *v0.real, *v0.imag]
            # A complex root stays in the upper half-plane (its conjugate is implied); a real
            # one may leave the axis either way: where two real roots coalesce into a complex
            # pair (a double root: the abscissa's minimiser in k for a delayed first-order
            # loop, Mazanti, Boussaada & Niculescu 2021) one becomes the lower member.
            real = abs(s0.imag) <= 1e-9 * (1.0 + abs(s0))
            lbx += [-np.inf, -np.inf if real else 0.0] + [-np.inf] * (2 * n)
            ubx += [np.inf] * (2 + 2 * n)
    if ball is not None:
        center, scale, radius = ball
        g.append(ca.sumsqr((k - ca.DM(center)) / ca.DM(scale)))
        lbg.append(-np.inf)
        ubg.append(radius**2)
    obj = t + mu * ca.sumsqr((k - ca.DM(kc)) / ca.DM(w))
    slack_pos = []
    if tracking is not None:
        tmodels, bounds, rho, t_cap = tracking
        ubx[d] = t_cap  # the epigraph variable t sits after the d entries
        for model in tmodels:
            txs, tx0, tlbx, tubx, tg, tlbg, tubg, tobj, offs = _tracking_terms(
                ca, model, k, k0, bounds, rho
            )
            slack_pos += [len(x0) + o for o in offs]
            xs += txs
            x0 += tx0
            lbx += tlbx
            ubx += tubx
            g += tg
            lbg += tlbg
            ubg += tubg
            obj += tobj
    solver = ca.nlpsol(
        "epi",
        "ipopt",
        {"x": ca.vertcat(*xs), "f": obj, "g": ca.vertcat(*g)},
        {
            "ipopt.print_level": 0,
            "print_time": False,
            # The start is the previous round's solution: a small initial barrier parameter
            # suits a warm start; 60 iterations suffice away from ties, and an unfinished
            # solve is still a candidate step (accepted only if certified better).
            "ipopt.max_iter": 60,
            "ipopt.tol": 1e-10,
            "ipopt.mu_init": 1e-3,
            "ipopt.sb": "yes",
            # a trial point where a constraint is not finite is IPOPT's to step back from (and
            # a failed solve is only a rejected step): no warning line per evaluation on stderr
            "show_eval_warnings": False,
        },
    )
    sol = solver(x0=ca.DM(x0), lbx=ca.DM(lbx), ubx=ca.DM(ubx), lbg=ca.DM(lbg), ubg=ca.DM(ubg))
    ok = solver.stats()["return_status"] in (
        "Solve_Succeeded",
        "Solved_To_Acceptable_Level",
    )
    x = np.array(sol["x"]).ravel()
    per = 2 + 2 * n
    roots, pos = [], d + 1
    for ss in seeds:
        roots.append([complex(x[pos + per * q], x[pos + per * q + 1]) for q in range(len(ss))])
        pos += per * len(ss)
    return x[:d], float(x[d]), ok, roots, [max(float(x[q]), 0.0) for q in slack_pos]


def initial_roots(problem, K, tau, count, hint=None):
    """Certified roots at the start: the engine at the size where its roots settle, then with
    ``hint``'s roots merged in (a RootsResult at the same point), the engine's growth last."""
    system = problem.with_gain(K, 1.0).system
    N = rightmost_roots(system, tau, count=count, certify=False).N or None
    r = certified_abscissa(problem, K, tau, count, N, thorough=False)
    if not r.certified and hint is not None:
        r = augmented_roots(problem, K, tau, r, hint.roots)
    if not r.certified:
        r = certified_abscissa(problem, K, tau, count, N, thorough=True)
    return r


def _stall_limit(rs, val, max_stalls):
    """Failed trust-region reductions tolerated: ``max_stalls`` at a tie of the rightmost roots
    (two or more within 1e-3 relative: a nonsmooth point, where the epigraph NLP is degenerate
    and IPOPT's failures are expected), else ``2 * max_stalls + 1`` (a smooth point: a failure
    there is a trust region too large for the model, worth shrinking further)."""
    tops = sorted((float(z.real) for r in rs for z in r.roots if z.imag >= 0), reverse=True)
    tied = len(tops) > 1 and tops[0] - tops[1] <= 1e-3 * (1 + abs(val))
    return max_stalls if tied else 2 * max_stalls + 1


def _stall_status(rs, val, max_stalls, stalls, trust, ok) -> str:
    """Why the descent stops after ``stalls`` failed reductions ("" while it goes on)."""
    if stalls >= _stall_limit(rs, val, max_stalls) or trust < 1e-6:
        word = "converged" if ok else "stalled"
        return f"{word} (no certified progress in {stalls} trust-region reductions)"
    return ""


class _Tracking:
    """The tracking bounds of one descent: their frequency-response models at every point
    (rebuilt around each round's gain: the NLP's model is affine there), the penalty of a gain
    and what the NLP needs."""

    def __init__(self, problem, entries, points, spec: dict, start_value: float):
        self.entries = entries
        self.bounds = {tuple(key.split(".", 1)): float(b) for key, b in spec["bounds"].items()}
        loop = spec.get("loop", "sampled")
        self.setups = [
            tracking_setup(problem, tau, float(spec["duration"]), loop) for tau in points
        ]
        self.rho = TRACKING_PRICE * (1.0 + abs(start_value))
        self._memo: dict = {}  # the last few gains' models and measures

    def _at(self, K):
        key = np.asarray(K, float).tobytes()
        if key not in self._memo:
            if len(self._memo) > 8:
                self._memo.clear()
            models = [su.model(K, self.entries) for su in self.setups]
            self._memo[key] = (models, [m.measures() for m in models])
        return self._memo[key]

    def models(self, K):
        return self._at(K)[0]

    def measures(self, K):
        return self._at(K)[1]

    def violations(self, K) -> float:
        """Sum over points and bounds of max(0, measure^2 / bound^2 - 1 - FEASIBLE_TOL)."""
        return sum(
            max(0.0, m[what][name] ** 2 / b**2 - 1.0 - FEASIBLE_TOL)
            for m in self.measures(K)
            for (what, name), b in self.bounds.items()
        )

    def penalty(self, K) -> float:
        return self.rho * self.violations(K)

    def feasible(self, K) -> bool:
        return self.violations(K) == 0.0

    def nlp(self, K, stable: bool):
        """(models, bounds, price, cap on t): the price None (hard bounds) when ``K`` meets
        them; from a stable ``K`` the NLP keeps t <= 0 (a steady-state error needs a stable
        loop: an unstable one has none, and its formula's value means nothing)."""
        price = None if self.feasible(K) else self.rho
        return self.models(K), self.bounds, price, 0.0 if stable else np.inf


class _Seeds(list):
    """Tracked upper-half-plane roots of one point, with the full root list for the radii."""

    all: np.ndarray


def _seeds(r, track):
    up = [z for z in r.roots if z.imag >= 0][:track]
    s = _Seeds(up)
    s.all = np.asarray(r.roots)
    return s


def descend(
    problem,
    K,
    entries,
    points,
    lo,
    hi,
    w,
    *,
    track: int = 4,
    max_track: int = 8,
    trust: float = 0.3,
    rounds: int = 80,
    mu: float = 1e-6,
    ball=None,
    max_stalls: int = 2,
    start_roots=None,
    tracking: dict | None = None,
    models=None,
) -> Descent:
    """Minimise max over ``points`` of Re s_dom over ``entries`` of K, certified (module doc).

    Parameters
    ----------
    problem : Problem
        A feedback-form problem (its plant, delay lines and kind).
    K : array
        The start gain; entries outside ``entries`` stay fixed.
    points : list of delay vectors
        The fixed delay points; the objective is the largest Re s_dom over them.
    lo, hi, w : arrays
        Bounds on the free entries and their scale (the trust region is ``trust * w``).
    track : int
        Upper-half-plane roots tracked per point at first; grows up to ``max_track`` whenever a
        root the NLP did not see overtakes the tracked ones.
    ball : (center, scale, radius), optional
        The constraint ``||(k - center) / scale|| <= radius`` (Pareto sweeps).
    tracking : dict, optional
        Tracking bounds imposed at every point: ``{"bounds": {"rms.x": b, "peak.x": b, ...},
        "duration": twin seconds, "loop": "sampled" | "continuous"}``, each measure the
        steady-state error of :mod:`design.grading.tracking`. The NLP holds them with elastic
        slacks priced at ``rho = TRACKING_PRICE (1 + |alpha_start|)`` per unit of relative
        violation (of the squared measure), and a step is taken when the certified merit
        ``alpha + rho sum max(0, measure^2 / bound^2 - 1)`` drops (an l1 exact penalty, as in
        Fletcher's S l1 QP): from an infeasible start the descent first restores the bounds,
        then descends among the gains that meet them. With ``models`` the bounds hold for
        ``problem`` at ``tracking["points"]`` (default: every point).
    models : list of Problem, optional
        One plant per point (the members of a robust design, :mod:`design.search.robust`:
        each reading of the model at each delay of the jitter box): the objective is then the
        worst case, one epigraph constraint per member's tracked roots. Default ``problem``
        at every point.
    """
    K = np.asarray(K, dtype=float)
    lo, hi, w = (np.asarray(v, float) for v in (lo, hi, w))
    kc = np.clip([K[i, j] for i, j in entries], lo, hi)
    if ball is not None:  # start inside the ball: shrink towards its centre if needed
        c, sc, rad = ball
        dist = np.linalg.norm((kc - c) / sc)
        if dist > rad:
            kc = c + (kc - c) * rad / dist
    K = with_entries(K, entries, kc)
    mods = list(models) if models is not None else [problem] * len(points)
    if len(mods) != len(points):
        raise ValueError(f"{len(mods)} models for {len(points)} points")
    rs = [
        initial_roots(mp, K, tau, 2 * track, h)
        for mp, tau, h in zip(mods, points, start_roots or [None] * len(points))
    ]
    Ns = [r.N or None for r in rs]
    val = max(float(r.dominant.real) for r in rs)
    start_value, evals, solves, status, rnd = val, len(points), 0, "rounds exhausted", 0
    stalls = 0
    trk = (
        _Tracking(problem, entries, tracking.get("points", points), tracking, val)
        if tracking
        else None
    )
    pen = trk.penalty(K) if trk else 0.0
    for rnd in range(1, rounds + 1):
        seeds = [_seeds(r, track) for r in rs]
        k0 = np.array([K[i, j] for i, j in entries])
        rlo = np.maximum(lo, k0 - trust * w)
        rhi = np.minimum(hi, k0 + trust * w)
        # With tracking bounds the merit is alpha + penalty on a stable gain; from an unstable
        # one (no steady state to bound) the descent first stabilises, on alpha alone, and a
        # stable gain never steps to an unstable one.
        stable = val < 0
        priced = trk is not None and stable
        tnlp = trk.nlp(K, stable) if trk else None
        kn, pred, ok, nlp_roots, slacks = _solve_round(
            problem, K, entries, points, seeds, rlo, rhi, w, k0, mu, ball, tnlp, models
        )
        solves += 1
        usable = bool(np.all(np.isfinite(kn)) and np.isfinite(pred))
        merit = val + (pen if priced else 0.0)
        pred_t, pred = pred, pred + (trk.rho * sum(slacks) if priced else 0.0)
        if not usable or pred >= merit - IMPROVE_TOL * (1 + abs(merit)):
            interior = usable and np.all((kn > rlo + 1e-9 * w) & (kn < rhi - 1e-9 * w))
            if ok and interior:
                status = "converged"  # the model has no descent within the region
                break
            stalls += 1
            trust *= 0.3
            stop = _stall_status(rs, val, max_stalls, stalls, trust, ok)
            if stop:
                status = stop
                break
            continue
        Kn = with_entries(K, entries, kn)
        rn = [
            certified_abscissa(mp, Kn, tau, 2 * track, N, thorough=False)
            for mp, tau, N in zip(mods, points, Ns)
        ]
        rn = [
            r if r.certified else augmented_roots(mp, Kn, tau, r, extra)
            for mp, r, tau, extra in zip(mods, rn, points, nlp_roots)
        ]
        evals += len(points)
        vn = max(float(r.dominant.real) for r in rn)
        good = all(r.certified for r in rn)
        pen_n = trk.penalty(Kn) if trk else 0.0
        overtaken = vn > pred_t + MODEL_TOL * (1 + abs(pred_t))
        if overtaken and track < max_track:
            track += 1
        merit_n = vn + (pen_n if priced else 0.0)
        if priced and vn >= 0:
            good = False  # a stable gain does not step to an unstable one
        if good and merit_n < merit - IMPROVE_TOL * (1 + abs(merit)):
            stalls = 0
            ratio = (merit - merit_n) / max(merit - pred, 1e-300)
            at_edge = np.any(np.isclose(kn, rlo) | np.isclose(kn, rhi))
            K, rs, val, pen = Kn, rn, vn, pen_n
            Ns = [r.N or None for r in rs]
            if ratio > 0.75 and at_edge:
                trust = min(2.0 * trust, 1.0)
            elif ratio < 0.25:
                trust *= 0.5
        else:
            stalls += 1
            trust *= 0.3
        stop = _stall_status(rs, val, max_stalls, stalls, trust, ok)
        if stop:
            status = stop
            break
    return Descent(
        K,
        val,
        start_value,
        tuple(rs),
        all(r.certified for r in rs),
        rnd,
        evals,
        solves,
        status,
        track,
        tuple(trk.measures(K)) if trk else (),
        trk.feasible(K) if trk else True,
    )
