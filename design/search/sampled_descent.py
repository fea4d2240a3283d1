"""A descent of the sampled loop's decay rate: the abscissa search's gain re-tuned for the loop
that runs (:mod:`design.grading.sampled`).

The continuous abscissa optimum is a nonsmooth point of the delay equation's spectrum (several
roots tie for the rightmost place), and the zero-order hold's half sample moves those tied roots
apart: the sampled loop's rate at that gain can be far from its own optimum (on
problems/cstr_sampled.toml the continuous optimum runs at -4.09 1/s, the sampled loop's own
optimum is -7.38 1/s). From it this descent minimises the largest sampled decay rate over the
delay points, ``f(k) = max_p rate(k, tau_p)``, over the free entries ``k`` within their bounds.

``rate = ln(rho) / Ts`` and its gradient come from the eigenvector pair of the sampled loop's
characteristic matrix (:meth:`ctcr.sampled.SampledLoop.rate_gradient`). ``f`` is smooth where
one mode is slowest and nonsmooth where several tie, which is where its minimisers lie (Burke,
Lewis & Overton 2005): the bounded quasi-Newton L-BFGS-B, which follows the gradient well until
the modes tie and then stops (Lewis & Overton 2013 on quasi-Newton steps at nonsmooth points),
is followed by a bounded Nelder-Mead from its end, with a simplex of a twentieth of the box,
that walks along the ridge of tied modes without derivatives. The result is a gain, not a
certificate: the search grades it like any candidate, with the certified sampled rate.

What remains: the certified CasADi epigraph of :mod:`design.search.epigraph` does this for the
continuous roots with one constraint per tied root; the sampled loop's roots are not yet among
its constraints.

References
----------
J. V. Burke, A. S. Lewis, M. L. Overton, SIAM J. Optim. 15(3), 2005.
A. S. Lewis, M. L. Overton, "Nonsmooth optimization via quasi-Newton methods", Math. Program.
141, 2013.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import minimize

from design.grading.grader import evaluate_gains
from ctcr.sampled import DENSE_MAX

from design.grading.sampled import sampled_loop, sampled_rate_gradient
from design.search.structure import with_entries

__all__ = ["sampled_descent", "sampled_retune", "wants_sampled"]


def sampled_descent(problem, K, entries, taus, lo, hi, budget: int = 300) -> dict:
    """Minimise the largest sampled decay rate over the points ``taus`` from the gain ``K``
    over its free ``entries`` within ``[lo, hi]`` (module docstring); ``budget`` evaluations
    of the rate per stage at most.

    Returns plain data: ``K`` (the final gain), ``start_value`` and ``value`` (the largest rate
    over the points at the start and at the end, 1/s, not certified), ``evaluations``,
    ``status`` (each stage's message) and ``seconds``.
    """
    t0 = time.perf_counter()
    K = np.asarray(K, dtype=float)
    idx = tuple(tuple(e) for e in entries)
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    k0 = np.clip([K[i, j] for i, j in idx], lo, hi)
    count = [0]

    def fg(k):
        count[0] += 1
        Kk = with_entries(K, idx, np.clip(k, lo, hi))
        best = None
        for tau in taus:
            rate, G = sampled_rate_gradient(problem, Kk, tau, 1)[0]
            if best is None or rate > best[0]:
                best = (rate, np.array([G[i, j] for i, j in idx]))
        return best

    start = fg(k0)[0]
    bounds = list(zip(lo, hi))
    q = minimize(fg, k0, jac=True, method="L-BFGS-B", bounds=bounds, options={"maxfun": budget})
    k1 = np.clip(q.x, lo, hi)
    simplex = np.vstack(
        [k1] + [k1 + np.eye(k1.size)[e] * (hi - lo)[e] / 20 for e in range(k1.size)]
    )
    simplex = np.clip(simplex, lo, hi)
    nm = minimize(
        lambda k: fg(k)[0],
        k1,
        method="Nelder-Mead",
        bounds=bounds,
        options={"maxfev": budget, "initial_simplex": simplex, "xatol": 1e-9, "fatol": 1e-10},
    )
    k = np.clip(nm.x, lo, hi)
    value = fg(k)[0]
    if not value < start:  # an uphill end leaves the gain where it was
        k, value = k0, start
    return {
        "K": with_entries(K, idx, k).tolist(),
        "start_value": float(start),
        "value": float(value),
        "evaluations": int(count[0]),
        "status": f"L-BFGS-B: {q.message}; Nelder-Mead: {nm.message}",
        "seconds": time.perf_counter() - t0,
    }


def wants_sampled(setting: str, graded) -> bool:
    """Whether the search re-tunes for the sampled loop: asked for (``loop = "sampled"``), or
    ``auto`` and the sampled loop grades one of the continuous optimum's ``graded`` points."""
    return setting == "sampled" or (setting == "auto" and any(g.loop == "sampled" for g in graded))


def _worst(graded):
    rates = [g.rate for g in graded]
    if not graded or any(r is None for r in rates) or not all(g.feasible for g in graded):
        return None
    return max(rates)


def sampled_retune(ctx, st, points, K, graded, label: str = "abscissa, sampled loop"):
    """The abscissa search's gain ``K`` (graded at ``points`` as ``graded``) re-tuned for the
    sampled loop when :func:`wants_sampled` (module docstring), graded at every point like any
    candidate. Returns ``(graded, K, info, others)``: the chosen gain's grades and gain (the
    re-tuned one when it is feasible at every point with a faster worst grading rate, else the
    given ones), what was done (plain data, None when nothing was) and the grades not chosen."""
    problem = ctx.problem
    setting = ctx.settings.get("loop", "auto")
    if (
        getattr(problem, "form", None) != "feedback"
        or problem.sample_period is None
        or not wants_sampled(setting, graded)
    ):
        return graded, K, None, []
    taus = [t for _, t in points]
    # a long buffer costs a sparse eigen-solve per evaluation (~0.1 s, against ~1 ms densely):
    # its descent gets a smaller budget, fixed by the size so that the result is reproducible
    size = max(sampled_loop(problem, K, tau)[0].size for tau in taus)
    budget = 300 if size <= DENSE_MAX else 40
    d = sampled_descent(problem, K, st.entries, taus, st.lo, st.hi, budget=budget)
    Ks = np.array(d["K"])
    graded_s = [
        evaluate_gains(ctx.executor, problem, [Ks], ctx.settings, [f"{label}, {n}"], tau)[0]
        for n, tau in points
    ]
    wc, ws = _worst(graded), _worst(graded_s)
    chosen = ws is not None and (wc is None or ws < wc)
    info = {
        "how": "L-BFGS-B then Nelder-Mead on the sampled loop's largest decay rate over the "
        "points, from the continuous optimum (design.search.sampled_descent)",
        "loop_setting": setting,
        "descent": d,
        "continuous_optimum_rate": wc,
        "retuned_rate": ws,
        "chosen": bool(chosen),
    }
    if chosen:
        return graded_s, Ks, info, graded
    return graded, K, info, graded_s
