"""The ``abscissa`` design mode: minimise Re s_dom at fixed delays over free entries of K.

From several starts (the problem's gain and seeded perturbations of it inside the bounds) the
certified epigraph descent of :mod:`design.search.epigraph` minimises the largest rightmost
root over the chosen delay points (the inherent delays by default). The spectral abscissa is
nonsmooth and nonconvex, so its minimisers are local (Burke, Lewis & Overton 2005) and the
multistart states every start's value and cost, not only the best. The best gain is then
verified by the CTCR map and, on the cart-pendulum, by the twin (:mod:`.verify`).

Default bounds (:func:`default_bounds`) come from the start gain K0 itself: entry (i, j) may
move by ``spread * max(|K0_ij|, sqrt(r_i c_j))`` either way, with ``r_i`` and ``c_j`` the largest
magnitudes in row i and column j of K0. The geometric mean is the entry's size under the
diagonal input and state scalings (K -> E K D^-1 scales entry (i, j), r_i and c_j by
e_i / d_j alike), so a zero entry still gets room of the right units, and any sign is allowed.

References
----------
J. V. Burke, A. S. Lewis, M. L. Overton, SIAM J. Optim. 15(3), 2005.
W. Michiels, S.-I. Niculescu, Stability, Control, and Computation for Time-Delay Systems, 2nd ed.,
SIAM, 2014, ch. 10 (fixed-order stabilisation by spectral-abscissa minimisation).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ctcr.errors import InputError

from design.search.epigraph import descend, with_entries
from design.grading.verify import bound_activity, json_safe, verify_gain

__all__ = [
    "AbscissaResult",
    "abscissa_search",
    "default_bounds",
    "run_starts",
    "start_points",
]


def default_bounds(K0, entries, spread: float = 2.0):
    """(lo, hi, w): bounds ``k0 -+ w`` with ``w = spread * max(|k0|, sqrt(r_i c_j))``.

    Raises InputError (``controller.K``) when K0 is zero in every row and column involved.
    """
    K0 = np.asarray(K0, float)
    r, c = np.abs(K0).max(axis=1), np.abs(K0).max(axis=0)
    k0 = np.array([K0[i, j] for i, j in entries])
    sc = np.array([np.sqrt(r[i] * c[j]) for i, j in entries])
    w = spread * np.maximum(np.abs(k0), sc)
    if np.any(w <= 0):
        bad = [list(e) for e, x in zip(entries, w) if x <= 0]
        raise InputError(
            "design.search.bounds",
            None,
            f"no default bounds for entries {bad}: their row and column of K are zero; give bounds",
        )
    return k0 - w, k0 + w, w


def start_points(k0, lo, hi, starts: int, seed: int, reach: float = 0.5):
    """The nominal ``k0`` and ``starts - 1`` seeded perturbations, each entry drawn uniformly
    within ``reach`` of the half-width of its bounds around k0, clipped to the bounds."""
    rng = np.random.default_rng(seed)
    half = 0.5 * (np.asarray(hi) - np.asarray(lo))
    pts = [np.clip(k0, lo, hi)]
    for _ in range(starts - 1):
        pts.append(np.clip(k0 + reach * half * rng.uniform(-1, 1, len(k0)), lo, hi))
    return pts


@dataclass(frozen=True)
class AbscissaResult:
    """The multistart abscissa minimisation, verified; :meth:`to_dict` is plain JSON data."""

    points: tuple  # ((name, (tau1, tau2)), ...)
    entries: tuple
    bounds: tuple
    bounds_source: str  # "default" (from K0) | "user"
    starts: tuple  # per start: value reached, evaluations, status, ...
    best_start: int
    K: np.ndarray
    re_sdom: float
    active_bounds: tuple
    verification: tuple  # verify_gain per point
    workers: int
    seconds: float
    status: str
    notes: tuple = field(default=())
    # certified RootsResult per point at the best gain, and per start (not JSON)
    roots: tuple = field(default=(), repr=False)
    start_roots: tuple = field(default=(), repr=False)

    @property
    def on_bound(self) -> bool:
        return bool(self.active_bounds)

    def to_dict(self) -> dict:
        nulls: list = []
        d = {
            "kind": "abscissa",
            "status": self.status,
            "points": [{"name": n, "tau": list(t)} for n, t in self.points],
            "entries": [list(e) for e in self.entries],
            "bounds": [list(b) for b in self.bounds],
            "bounds_source": self.bounds_source,
            "starts": list(self.starts),
            "best_start": self.best_start,
            "K": np.asarray(self.K).tolist(),
            "re_sdom": self.re_sdom,
            "free_values": [float(self.K[i, j]) for i, j in self.entries],
            "active_bounds": list(self.active_bounds),
            "on_bound": self.on_bound,
            "verification": list(self.verification),
            "workers": self.workers,
            "seconds": self.seconds,
            "notes": list(self.notes),
        }
        out = json_safe(d, "", nulls)
        out["nulls"] = nulls
        return out


def _one_start(task):
    problem, K, entries, taus, lo, hi, w, k_start, opts = task
    t0 = time.perf_counter()
    d = descend(problem, with_entries(K, entries, k_start), entries, taus, lo, hi, w, **opts)
    return {
        "start": [float(x) for x in k_start],
        "start_value": d.start_value,
        "value": d.value,
        "certified": d.certified,
        "rounds": d.rounds,
        "evaluations": d.evaluations,
        "nlp_solves": d.solves,
        "status": d.status,
        "tracked": d.tracked,
        "seconds": time.perf_counter() - t0,
        "K": d.K.tolist(),
        "_roots": d.roots,
    }


def run_starts(tasks, workers: int):
    """Run descent tasks in this process (``workers == 1``) or in a local process pool."""
    if workers <= 1 or len(tasks) <= 1:
        return [_one_start(t) for t in tasks]
    from concurrent.futures import ProcessPoolExecutor

    from design.execution.pool import init_worker

    with ProcessPoolExecutor(min(workers, len(tasks)), initializer=init_worker) as pool:
        return list(pool.map(_one_start, tasks))


def abscissa_search(
    problem, K, spec, workers: int = 1, *, verify: bool = True, ball=None
) -> AbscissaResult:
    """Minimise the largest Re s_dom over ``spec.points`` from ``spec.starts`` starts.

    Parameters
    ----------
    problem : Problem
        Feedback form, with the gain's plant and delay lines.
    K : array
        The nominal gain (first start; fixed entries keep its values).
    spec : DesignSpec
        ``entries``, ``bounds`` (empty: :func:`default_bounds`), ``points``, ``starts``,
        ``seed``, ``spread``, ``track``, ``margin_samples``, ``constraints``, ``twin_duration``.
    workers : int
        Local processes for the starts (1: in this process).
    ball : (center, scale, radius), optional
        Restricts ``||(k - center) / scale|| <= radius`` (used by the Pareto sweep).
    """
    t0 = time.perf_counter()
    K = np.asarray(K, float)
    entries = tuple(tuple(e) for e in spec.entries)
    k0 = np.array([K[i, j] for i, j in entries])
    if spec.bounds:
        lo, hi = (np.array(v, float) for v in zip(*spec.bounds))
        w = np.maximum(0.5 * (hi - lo), 1e-12)
        source = "user"
    else:
        lo, hi, w = default_bounds(K, entries, spec.spread)
        source = "default"
    points = spec.resolve_points(problem)
    taus = [t for _, t in points]
    opts = {"track": spec.track}
    if ball is not None:
        opts["ball"] = ball
    tasks = [
        (problem, K, entries, taus, lo, hi, w, ks, opts)
        for ks in start_points(k0, lo, hi, spec.starts, spec.seed)
    ]
    runs = run_starts(tasks, workers)
    ok = [i for i, r in enumerate(runs) if r["certified"]]
    pool = ok or list(range(len(runs)))
    best = min(pool, key=lambda i: runs[i]["value"])
    Kb = np.array(runs[best]["K"])
    roots = runs[best]["_roots"]
    kb = np.array([Kb[i, j] for i, j in entries])
    active = tuple(bound_activity(kb, lo, hi, entries))
    ver = []
    if verify:
        for (name, tau), r in zip(points, roots):
            v = verify_gain(
                problem,
                Kb,
                tau,
                r,
                margin_samples=0,
                twin_duration=spec.twin_duration,
                constraints=spec.constraints,
            )
            v["point"] = name
            ver.append(v)
    val = float(runs[best]["value"])
    if val >= 0:
        status = "no stabilising gain found"
    elif verify and not all(v["ok"] for v in ver):
        status = "verification failed"
    else:
        status = "ok"
    start_roots = tuple(r.pop("_roots") for r in runs)
    return AbscissaResult(
        points=tuple(points),
        entries=entries,
        bounds=tuple(zip(lo.tolist(), hi.tolist())),
        bounds_source=source,
        starts=tuple(runs),
        best_start=int(best),
        K=Kb,
        re_sdom=val,
        active_bounds=active,
        verification=tuple(ver),
        workers=int(workers),
        seconds=time.perf_counter() - t0,
        status=status,
        roots=tuple(roots),
        start_roots=start_roots,
    )
