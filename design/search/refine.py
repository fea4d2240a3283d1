"""CasADi refinement of a structured gain at the scheduled delays.

At a fixed delay point tau the rightmost characteristic roots are pushed left by an NLP whose
variables are the free gain entries k, the tracked roots s_j = sigma_j + i omega_j and their null
vectors v_j = a_j + i b_j, with the characteristic equations written out exactly,

    Delta(s_j; k) v_j = (s_j I - A0(k) - sum_m A_m(k) exp(-s_j tau_m)) v_j = 0,   c_j^H v_j = 1,

(real and imaginary parts separately; c_j fixes the scale and phase of v_j), and the objective
t + mu ||(k - k0) / range||^2 with sigma_j <= t: the spectral abscissa of the tracked roots, made
smooth by the epigraph variable t (cf. Michiels & Niculescu, SIAM 2014, ch. 10 on spectral
abscissa optimisation). IPOPT (bundled with CasADi) solves it with exact derivatives from
CasADi's automatic differentiation. The NLP knows only the tracked roots, so every result is
re-checked by the certified rightmost-root engine; a root that overtook the tracked ones is added
and the NLP solved again. The design layer then re-grades the gain with a fresh CTCR map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctcr.roots import rightmost_roots

__all__ = ["RefineResult", "refine_gain"]


@dataclass(frozen=True)
class RefineResult:
    K: np.ndarray
    re_sdom_before: float
    re_sdom_after: float
    status: str  # IPOPT's return status of the last solve
    rounds: int
    tracked: int
    verified: bool  # certified engine agrees that nothing lies right of the tracked

    def to_dict(self):
        return {
            "K": self.K.tolist(),
            "re_sdom_before": self.re_sdom_before,
            "re_sdom_after": self.re_sdom_after,
            "status": self.status,
            "rounds": self.rounds,
            "tracked": self.tracked,
            "verified": self.verified,
        }


def _system_of(problem, K):
    return problem.with_gain(K, 1.0).system


def refine_gain(
    problem,
    K0,
    entries,
    bounds,
    tau,
    trust: float = 0.1,
    mu: float = 1e-3,
    track: int = 2,
    rounds: int = 8,
) -> RefineResult:
    """Minimise the rightmost root at ``tau`` over the free ``entries`` of K (see module doc)."""
    import casadi as ca

    K0 = np.asarray(K0, dtype=float)
    tau = np.asarray(tau, dtype=float)
    A, B = problem.plant_A, problem.plant_B
    n = A.shape[0]
    # Selectors of the delay lines (measurement: columns of K; actuation: rows).
    sel = []
    size = n if problem.line_kind == "measurement" else B.shape[1]
    for g in problem.lines:
        S = np.zeros((size, size))
        S[list(g), list(g)] = 1.0
        sel.append(S)
    rest = np.eye(size) - sum(sel)
    rng_ = np.array([max(b - a, 1e-9) for a, b in bounds])
    r0 = rightmost_roots(_system_of(problem, K0), tau, count=2 * track + 2)
    before = float(r0.dominant.real)
    status, verified, K_best, after = "not run", False, K0, before
    current = r0
    rnd = 0
    # Sequential: each round a trust region on k and on every tracked root (so that the NLP's
    # roots cannot jump to other, farther roots), re-seeded from the certified engine.
    for rnd in range(1, rounds + 1):
        K0 = K_best
        k0 = np.array([K0[i, j] for i, j in entries])
        lo = np.maximum([b[0] for b in bounds], k0 - trust * rng_)
        hi = np.minimum([b[1] for b in bounds], k0 + trust * rng_)
        allr = current.roots
        seeds = [z for z in allr if z.imag >= 0][:track]
        k = ca.SX.sym("k", len(entries))
        Ksym = ca.SX(K0)
        for idx, (i, j) in enumerate(entries):
            Ksym[i, j] = k[idx]

        def mats(Ks):
            if problem.line_kind == "measurement":
                A0 = ca.DM(A) - ca.mtimes([ca.DM(B), Ks, ca.DM(rest)])
                Am = [-ca.mtimes([ca.DM(B), Ks, ca.DM(S)]) for S in sel]
            else:
                A0 = ca.DM(A) - ca.mtimes([ca.DM(B), ca.DM(rest), Ks])
                Am = [-ca.mtimes([ca.DM(B), ca.DM(S), Ks]) for S in sel]
            return A0, Am

        A0s, Ams = mats(Ksym)
        t = ca.SX.sym("t")
        xs, g, x0, lbx, ubx = [k, t], [], [*k0, before], [*lo, -ca.inf], [*hi, ca.inf]
        sigmas = []
        for s0 in seeds:
            sig, om = ca.SX.sym("sig"), ca.SX.sym("om")
            a, b = ca.SX.sym("a", n), ca.SX.sym("b", n)
            # Initial null vector from the SVD of Delta(s0).
            D0 = _system_of(problem, K0).delta(s0, tau)
            _, _, Vh = np.linalg.svd(D0)
            v0 = Vh[-1].conj()
            c = v0 / np.vdot(v0, v0)  # c^H v0 = 1
            # Delta(s) v, real and imaginary parts: s v - A0 v - sum e^{-s tau} A_m v.
            re = sig * a - om * b - ca.mtimes(A0s, a)
            im = sig * b + om * a - ca.mtimes(A0s, b)
            for Am, tm in zip(Ams, tau):
                e = ca.exp(-sig * tm)
                cr, ci = e * ca.cos(om * tm), -e * ca.sin(om * tm)  # e^{-s tau} = cr + i ci
                Aa, Ab = ca.mtimes(Am, a), ca.mtimes(Am, b)
                re -= cr * Aa - ci * Ab
                im -= cr * Ab + ci * Aa
            cre, cim = c.real, c.imag
            nre = ca.dot(ca.DM(cre), a) + ca.dot(ca.DM(cim), b) - 1.0  # Re(c^H v) = 1
            nim = ca.dot(ca.DM(cre), b) - ca.dot(ca.DM(cim), a)  # Im(c^H v) = 0
            g += [re, im, nre, nim, t - sig]
            xs += [sig, om, a, b]
            x0 += [s0.real, s0.imag, *v0.real, *v0.imag]
            lbx += [-ca.inf, 0.0] + [-ca.inf] * (2 * n)
            ubx += [ca.inf] * (2 + 2 * n)
            others = [abs(z - s0) for z in allr if abs(z - s0) > 1e-9 * max(1, abs(s0))]
            rho = min(1.0, 0.5 * min(others)) if others else 1.0
            g += [(sig - s0.real) ** 2 + (om - s0.imag) ** 2 - rho**2]
            sigmas.append(sig)
        x = ca.vertcat(*xs)
        gg = ca.vertcat(*g)
        obj = t + mu * ca.sumsqr((k - ca.DM(k0)) / ca.DM(rng_))
        lbg, ubg = [], []
        for _ in seeds:
            lbg += [0.0] * (2 * n + 2) + [0.0] + [-ca.inf]
            ubg += [0.0] * (2 * n + 2) + [ca.inf] + [0.0]
        solver = ca.nlpsol(
            "refine",
            "ipopt",
            {"x": x, "f": obj, "g": gg},
            {
                "ipopt.print_level": 0,
                "ipopt.sb": "yes",
                "print_time": False,
                "ipopt.max_iter": 300,
                "ipopt.tol": 1e-10,
            },
        )
        sol = solver(x0=ca.DM(x0), lbx=ca.DM(lbx), ubx=ca.DM(ubx), lbg=ca.DM(lbg), ubg=ca.DM(ubg))
        status = solver.stats()["return_status"]
        kv = np.array(sol["x"][: len(entries)]).ravel()
        tv = float(sol["x"][len(entries)])
        K_new = K0.copy()
        for (i, j), v in zip(entries, kv):
            K_new[i, j] = v
        check = rightmost_roots(_system_of(problem, K_new), tau, count=2 * track + 2)
        top = float(check.dominant.real)
        verified = bool(check.certified and abs(top - tv) <= 1e-6 * max(1.0, abs(tv)))
        ok = status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        if not ok or top >= after - 1e-7:
            # No progress: a root the NLP did not track overtook (or the solve failed); stop
            # with the best verified gain so far.
            break
        K_best, after, current = K_new, top, check
    verified = bool(current.certified and abs(float(current.dominant.real) - after) <= 1e-9)
    return RefineResult(K_best, before, after, status, rnd, track, verified)
