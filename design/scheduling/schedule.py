"""Delay scheduling: prolong the inherent delays into the best place of a stable region.

(About 600 lines, above the project's usual 400: the scheduled and the fixed operating point
share the verdict, margin and certified-root checks and the Schedule type they return, and the
search's batching over an executor belongs with the decisions it must leave unchanged.)

Given the inherent delays tau_0 and the sample period Ts, the admissible scheduled points are
tau = tau_0 + Ts k (k a vector of non-negative whole numbers of samples, so the hold buffers can
realise them exactly) inside the mapped box. A point is *safe with margin q* when a jitter of up
to q samples in every delay cannot leave its stable region (:mod:`design.scheduling.regions`: the
square of
half-width q Ts inside a pocket of the exact CTCR map for two delays, the interval for one delay,
the grid points of the jitter cube for three or more). Among the safe points the schedule
minimises the rightmost characteristic root Re s_dom (Olgac, Ergenc & Sipahi, J. Vib. Control
11, 2005; the seed paper, section V-ii) plus the cost of the added delay:

    J(k) = Re s_dom(tau_0 + Ts k) + w * D(k),    D(k) = Ts * sum(k)  (s of delay added),

so a prolongation must buy at least ``w`` (1/s) of Re s_dom per second of added delay. Delay is
not free: a longer hold is more dead time for references and disturbances, more buffer and, on a
real loop, more exposure to delay uncertainty. The default weight is scale-free,

    w = DELAY_COST * |Re lambda_ref|^2,

with lambda_ref the rightmost eigenvalue of the delay-free closed loop (time constant
T_ref = 1 / |Re lambda_ref|): each T_ref of added delay must improve Re s_dom by at least
DELAY_COST = 5 % of |Re lambda_ref|. On a slow plant (T_ref ~ 60 s) ten seconds of added delay
then need ~0.8 % better Re s_dom, not 0.2 %. ``delay_weight=0`` gives the pure Re s_dom search.

Search: a lattice of admissible points over each region (stride chosen so that about
``coarse`` points are graded), then a discrete descent on the sample grid from the best few, with
steps halving down to one sample. The rightmost roots of the final point are recomputed with the
certified engine and the point is re-checked (CTCR for one and two delays, the certified
unstable-root count for more). The search is local after the coarse stage: it finds the best
point of the lattice's best basins.

Over an executor (:class:`design.execution.pool.Executor`, the command line's ``--workers`` and
``--dask``) the points are graded in batches: the lattice at once, each descent step's
neighbours at once, and for three or more delays the jitter cubes of the moves up to the next
one that may improve. The moves are still judged one by one in their order, on the same numbers,
so the schedule is the one computed in-process. Graded points kept in the executor's store are
reused, but not trusted with the answer: the values it rests on (the chosen and the fastest
point's Re s_dom, the verdicts of the chosen point's jitter cubes) are recomputed, and where one
disagrees its entry is set aside and the search runs again.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ctcr.display import html_table
from ctcr.errors import ConsistencyError, InputError
from ctcr.roots import rightmost_roots
from ctcr.system import check_number

from design.execution.store import Codec, number
from design.scheduling.regions import regions_of

__all__ = [
    "DELAY_COST",
    "RE_SDOM",
    "Schedule",
    "default_delay_weight",
    "fixed_point",
    "re_sdom_task",
    "roots_summary",
    "schedule_delays",
]

#: Default cost of delay: the fraction of |Re lambda_ref| that each delay-free closed-loop time
#: constant of added delay must buy (see the module docstring).
DELAY_COST = 0.05


@dataclass(frozen=True)
class Schedule:
    """The scheduling recommendation; ``feasible`` False when no safe point exists.

    ``boundary_distance`` is None when the box holds no stability boundary (or, for three or
    more delays, when no exact map exists); ``boundary_note`` then says which.
    """

    inherent: tuple
    sample_period: float
    margin_samples: int
    feasible: bool
    tau: tuple | None = None  # the scheduled delays
    samples_added: tuple | None = None  # hold-buffer lengths, whole samples per line
    re_sdom: float | None = None
    s_dom: tuple | None = None  # (re, im)
    time_constant: float | None = None
    pocket: int | None = None
    boundary_distance: float | None = None  # to the nearest stability boundary, s
    safe_margin_samples: int | None = None  # largest q for which the point is safe
    inherent_verdict: str = ""
    inherent_re_sdom: float | None = None
    graded_points: int = 0
    reason: str = ""
    delay_weight: float = 0.0  # w, 1/s per s of added delay
    delay_weight_rule: str = ""
    objective: float | None = None  # Re s_dom + w * added delay at the chosen point
    fastest: dict | None = None  # best Re s_dom graded, ignoring the delay cost
    boundary_note: str = ""
    regions: str = ""  # plane | intervals | grid
    rule: str = "scheduled"  # scheduled (from the inherent delays) | fixed (the point given)
    roots: dict | None = None  # the certified rightmost roots at tau: roots_summary()

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}

    def __repr__(self) -> str:
        if not self.feasible:
            return f"Schedule(infeasible from {list(self.inherent)}: {self.reason})"
        return (
            f"Schedule({list(self.inherent)} -> {[round(t, 6) for t in self.tau]} s, "
            f"+{list(self.samples_added)} samples, Re s_dom {self.re_sdom:.4g} 1/s, "
            f"margin {self.safe_margin_samples} samples)"
        )

    def _repr_html_(self) -> str:
        """The recommendation as a table for notebooks (:func:`ctcr.display.html_table`)."""
        rows = [
            ("feasible", self.feasible),
            ("rule", self.rule),
            ("inherent delays (s)", list(self.inherent)),
            ("verdict at the inherent delays", self.inherent_verdict or None),
            ("Re s_dom at the inherent delays (1/s)", self.inherent_re_sdom),
            ("scheduled delays (s)", self.tau),
            ("samples added per line", self.samples_added),
            ("sample period (s)", self.sample_period),
            ("Re s_dom there (1/s)", self.re_sdom),
            ("s_dom there (1/s)", None if self.s_dom is None else complex(*self.s_dom)),
            ("time constant (s)", self.time_constant),
            ("safe against a jitter of (samples)", self.safe_margin_samples),
            ("distance to the nearest boundary (s)", self.boundary_distance),
            ("cost of added delay w (1/s per s)", self.delay_weight),
            ("points graded", self.graded_points),
            ("reason" if self.reason else None, self.reason),
        ]
        return html_table("Delay schedule", rows)

    def plot(self, ax=None, stability=None):
        """Draw the schedule into ``ax`` and return it (a new Figure without one): the
        inherent and the scheduled delays, the move and the jitter square, over the map
        ``stability`` when given (:func:`reports.notebook.plot_schedule`)."""
        from reports.notebook import plot_schedule  # lazy: matplotlib, only when drawn

        return plot_schedule(self, ax, stability)


def default_delay_weight(system, time_unit: str = "s") -> tuple:
    """(w, rule): the default delay weight of ``system`` and the sentence that explains it, in
    the problem's ``time_unit`` (the system's own: nothing is converted)."""
    t = time_unit
    lam = np.linalg.eigvals(system.delay_free)
    re = float(np.max(lam.real))
    if re < 0:
        rate = abs(re)
        src = (
            f"|Re lambda_ref| = {rate:.3g} 1/{t}, the delay-free closed loop's rightmost eigenvalue"
        )
    else:
        # Delay-free loop not stable: use the size of its fastest mode as the time scale.
        rate = float(np.max(np.abs(lam))) or 1.0
        src = f"|lambda|max = {rate:.3g} 1/{t} (the delay-free closed loop is not stable)"
    w = DELAY_COST * rate**2
    return w, (
        f"w = {DELAY_COST:g} |Re lambda_ref|^2 = {w:.3g} 1/{t} per {t} of added delay "
        f"({src}): each {1 / rate:.3g} {t} of added delay must improve Re s_dom by "
        f"{DELAY_COST * rate:.3g} 1/{t}"
    )


def roots_summary(r) -> dict:
    """Plain data of a :class:`ctcr.roots.RootsResult` at an operating point: ``re_sdom``,
    ``s_dom`` ([re, im], 1/s), ``certified``, ``status``, ``N``, ``cut`` and ``unstable`` (the
    count of roots right of the axis), ``rightmost`` (the roots found, [re, im] each, the upper
    member of each conjugate pair, rightmost first)."""
    s = r.dominant
    return {
        "re_sdom": float(s.real),
        "s_dom": [float(s.real), float(s.imag)],
        "certified": bool(r.certified),
        "status": str(r.status),
        "N": int(r.N),
        "cut": float(r.cut),
        "unstable": int(r.unstable_count()),
        "rightmost": [[float(z.real), float(z.imag)] for z in r.roots if z.imag >= 0],
    }


def fixed_point(
    m,
    system,
    tau,
    inherent,
    Ts,
    margin_samples: int = 0,
    box=None,
    final=None,
    time_unit: str = "s",
) -> Schedule:
    """The operating point ``tau`` held where it is, checked as a schedule's point is.

    Its verdict (CTCR for one and two delays, the certified root count for more), the largest
    whole-sample jitter margin it is safe with, its distance to the nearest boundary and its
    certified rightmost roots, as a :class:`Schedule` with ``rule = "fixed"``; ``feasible`` when it
    is stable with ``margin_samples``. ``samples_added`` is ``(tau - inherent) / Ts`` when that is
    whole and non-negative (the hold buffers can realise the point), else None. ``final`` as in
    :func:`schedule_delays`. Raises ConsistencyError when the map says stable and the certified
    roots do not. ``time_unit`` is the problem's, for the texts.
    """
    R = regions_of(m, system, box)
    tau = _checked_point(R, tau, Ts, "tau")
    inherent = tau if inherent is None else np.asarray(inherent, dtype=float).reshape(-1)
    w, rule = default_delay_weight(system, time_unit)
    k = (tau - inherent) / Ts
    whole = bool(np.all(np.abs(k - np.round(k)) <= 1e-6) and np.all(np.round(k) >= 0))
    base = _base(R, system, inherent, Ts, margin_samples, w, rule) | {
        "rule": "fixed",
        "tau": tuple(tau.tolist()),
        "samples_added": tuple(int(x) for x in np.round(k)) if whole else None,
    }
    verdict, _ = R.verdict(tau)
    if verdict != "stable":
        return Schedule(**base, feasible=False, reason=f"the operating point is {verdict}")
    at = _stable_point(R, system, tau, final, "operating point")
    q = _largest_margin(R, tau, Ts, -1, margin_samples)
    safe = q >= margin_samples
    return Schedule(
        **base,
        **at,
        feasible=safe,
        safe_margin_samples=max(int(q), 0),
        reason=""
        if safe
        else f"stable, but not safe with a margin of {margin_samples} sample(s) (safe with {q})",
        objective=float(at["re_sdom"] + w * Ts * (np.sum(k) if whole else 0.0)),
    )


def _checked_point(R, tau, Ts, name: str) -> np.ndarray:
    """``tau`` as a vector of ``R.m`` non-negative delays inside the map's box, with a positive
    sample period ``Ts``; InputError naming ``name`` (or ``sample_period``) otherwise."""
    tau = np.asarray(tau, dtype=float).reshape(-1)
    if tau.shape != (R.m,) or np.any(~np.isfinite(tau)) or np.any(tau < 0):
        raise InputError(name, tau.tolist(), f"must be {R.m} non-negative delay(s)")
    if not (np.isfinite(Ts) and Ts > 0):
        raise InputError("sample_period", Ts, "must be positive")
    if np.any(tau > R.hi + 1e-12) or np.any(tau < R.lo - 1e-12):
        raise InputError(
            name,
            tau.tolist(),
            f"lies outside the map's box {[[float(a), float(b)] for a, b in zip(R.lo, R.hi)]}",
        )
    return tau


def _stable_point(R, system, tau, final, what: str) -> dict:
    """The Schedule fields of the point ``tau`` that the map calls stable: its certified
    rightmost roots (``final`` as in :func:`schedule_delays`), pocket and distance to the
    boundary. Raises ConsistencyError when the certified roots say it is not stable."""
    re, roots = final(tau) if final is not None else _re_sdom(system, tau, certify=True)
    if re >= 0:
        raise ConsistencyError(
            f"{what} {tau.tolist()} has Re s_dom = {re} >= 0 while it is stable by "
            f"{'CTCR' if R.kind != 'grid' else 'the root count'}"
        )
    dist, note = _boundary(R, tau)
    s = roots.dominant
    return {
        "re_sdom": re,
        "s_dom": (float(s.real), float(s.imag)),
        "time_constant": 1.0 / abs(re),
        "pocket": int(R.pocket_of(tau[None, :], 0.0)[0]),
        "boundary_distance": dist,
        "boundary_note": note,
        "roots": roots_summary(roots),
    }


def _base(R, system, inherent, Ts, margin_samples, w, rule) -> dict:
    """The fields every Schedule has: the inherent point's verdict and certified Re s_dom, the
    sample grid, the margin asked for and the delay weight."""
    v0, _ = R.verdict(inherent)
    re0 = _re_sdom(system, inherent, certify=True)[0] if v0 == "stable" else None
    return {
        "inherent": tuple(inherent.tolist()),
        "sample_period": float(Ts),
        "margin_samples": int(margin_samples),
        "inherent_verdict": v0,
        "inherent_re_sdom": re0,
        "delay_weight": float(w),
        "delay_weight_rule": rule,
        "regions": R.kind,
    }


def _largest_margin(R, tau, Ts, q: int, margin_samples: int, executor=None, key=None) -> int:
    """The largest whole-sample jitter margin, from ``q`` up, that ``tau`` is safe with: up to
    10,000 samples where the pocket geometry answers cheaply, ``margin_samples + 4`` on the
    grid of three or more delays (each step there costs certified roots at a cube of points,
    graded in one batch over ``executor`` when one is given)."""
    q_cap = 10_000 if R.kind != "grid" else margin_samples + 4
    while q < q_cap:
        R.prefetch(tau[None, :], (q + 1) * Ts, executor, key)
        if R.pocket_of(tau[None, :], (q + 1) * Ts)[0] < 0:
            break
        q += 1
    return q


def _boundary(R, tau) -> tuple:
    """(distance to the nearest stability boundary or None, the note saying why it is None)."""
    dist = R.boundary_distance(tau)
    if dist is not None:
        return dist, ""
    if R.kind != "grid":
        return None, "no stability boundary inside the box"
    return None, "not computed: no exact map for three or more delays"


def _re_sdom(system, tau, certify=False, N=None):
    r = rightmost_roots(system, tau, count=2, certify=certify, N=N)
    return float(r.dominant.real), r


def re_sdom_task(task) -> dict:
    """Re s_dom at one delay point as the search grades it, ``task = (system, tau, N)``: the
    rightmost roots at the fixed discretisation size ``N`` (None: the engine's own), as plain
    data ``{"re_sdom": float}``. Top level, so picklable: the search maps it over an
    executor's workers (:func:`schedule_delays`)."""
    system, tau, N = task
    return {"re_sdom": _re_sdom(system, np.asarray(tau, dtype=float), N=N)[0]}


def _decode_re(d: dict) -> dict:
    if not isinstance(d, dict) or set(d) != {"re_sdom"}:
        raise ValueError("a graded schedule point has exactly the field re_sdom")
    return {"re_sdom": number(d["re_sdom"], "re_sdom")}


#: How the search's graded points are kept in the candidate store: one finite number (a
#: non-finite one is not stored, :meth:`~design.execution.store.CandidateStore.put`).
RE_SDOM = Codec(encode=lambda r: {"re_sdom": float(r["re_sdom"])}, decode=_decode_re)


def _disproved(executor, system, N, point, served, ks, cache) -> int:
    """Recompute (never from the store) Re s_dom of those of ``ks`` that were read from the
    store (``served``: sample vector -> store key); each that disagrees with ``cache`` is set
    aside in the store. Returns how many disagreed."""
    todo = [k for k in dict.fromkeys(ks) if k in served]
    if not todo:
        return 0
    fresh = executor.map(re_sdom_task, [(system, point(k).tolist(), N or None) for k in todo])
    wrong = 0
    for k, r in zip(todo, fresh):
        store_key = served.pop(k)
        if float(r["re_sdom"]) != cache[k]:
            wrong += 1
            executor.store.set_aside(
                store_key,
                f"Re s_dom {cache[k]} at samples {list(k)}; recomputed: {r['re_sdom']}",
                what="disproved",
            )
    return wrong


def _whole(k) -> tuple:
    """A sample vector as a tuple of ints (the search's cache key)."""
    return tuple(int(x) for x in k)


def _directions(m):
    """Descent moves on the sample grid: all of {-1, 0, 1}^m for m <= 3, the axes beyond."""
    if m <= 3:
        return [np.array(d) for d in itertools.product((0, 1, -1), repeat=m) if any(d)]
    eye = np.eye(m, dtype=int)
    return [s * e for e in eye for s in (1, -1)]


def schedule_delays(
    m,
    system,
    inherent,
    Ts,
    margin_samples: int = 1,
    coarse: int = 120,
    starts: int = 3,
    sdom=None,
    delay_weight: float | None = None,
    box=None,
    final=None,
    executor=None,
    key=None,
    time_unit: str = "s",
) -> Schedule:
    """The best safe scheduled point reachable by prolonging ``inherent`` (see module doc).

    Parameters
    ----------
    m : StabilityMap, SingleDelayMap, regions (:mod:`design.scheduling.regions`) or None
        The exact map (one or two delays); None for three or more delays, with ``box``.
    system : DelaySystem
    inherent : sequence of float
        One inherent delay per line (s).
    Ts : float
        Sample period (s); delays are prolonged in whole samples.
    margin_samples : int
        Required jitter margin in samples.
    coarse, starts : int
        Lattice points graded, descents started from the best.
    sdom : callable, optional
        tau -> Re s_dom used by the search (default: rightmost roots at a fixed size).
    delay_weight : float, optional
        w in 1/s per second of added delay; default :func:`default_delay_weight`.
    box : [[min, max], ...], optional
        The box for three or more delays (with ``m=None``).
    final : callable, optional
        tau -> (Re s_dom, RootsResult): the certified roots of the chosen point, for a caller
        with better root approximations near ties (default: certified rightmost roots).
    executor : design.execution.pool.Executor, optional
        Where the search grades its points: each batch of them (the lattice, a descent step's
        neighbours, the jitter cubes of three or more delays) goes through one
        :meth:`~design.execution.pool.Executor.map` (:func:`re_sdom_task` for Re s_dom with the
        default ``sdom``, :func:`design.scheduling.regions.point_verdict_task` for the verdicts
        of three or more delays). None (the default) grades each point in this process when the
        search asks for it. The search takes the same decisions from the same numbers either
        way, so the schedule is the same with or without an executor: a batch only computes
        ahead what the search may ask for next, and ``graded_points`` and ``fastest`` count
        only the points the search consulted.
    key : callable, optional
        Plain data naming one graded point (``{"what": "re_sdom" | "verdict", "tau": [...],
        ...}``) -> its content key in the executor's store, for a caller that knows what the
        system is (the command line: the closed loop's matrices). None stores nothing.
    time_unit : str
        The problem's unit of time, for the texts (the delay cost's rule); the numbers are the
        system's own, in that unit.
    """
    R = regions_of(m, system, box)
    k_m = R.m
    inherent = _checked_point(R, inherent, Ts, "inherent")
    if not isinstance(margin_samples, (int, np.integer)) or margin_samples < 0:
        raise InputError("margin_samples", margin_samples, "must be a whole number >= 0")
    if delay_weight is None:
        w, rule = default_delay_weight(system, time_unit)
    else:
        w = check_number(delay_weight, "delay_weight", nonneg=True)
        rule = f"w = {w:.3g} 1/{time_unit} per {time_unit} of added delay (given)"
    hi = R.hi
    base = _base(R, system, inherent, Ts, margin_samples, w, rule)
    half = margin_samples * Ts
    kmax = np.floor((hi - inherent) / Ts + 1e-9).astype(int)
    cheap = R.kind != "grid"  # pocket geometry: safety is cheap to test
    cand = {}
    target = max(coarse / max(R.count, 1), 1)
    for i in range(R.count):
        blo, bhi = R.bounds(i)
        k_lo = np.maximum(np.ceil((blo - inherent) / Ts - 1e-9), 0).astype(int)
        k_hi = np.minimum(np.floor((bhi - inherent) / Ts + 1e-9), kmax).astype(int)
        if np.any(k_hi < k_lo):
            continue
        n_total = float(np.prod((k_hi - k_lo + 1).astype(float)))
        stride = max(1, int(np.ceil((n_total * R.fill(i) / target) ** (1.0 / k_m))))
        axes = [np.arange(k_lo[d], k_hi[d] + 1, stride) for d in range(k_m)]
        ks = np.array(list(itertools.product(*axes)), dtype=int).reshape(-1, k_m)
        if cheap:
            ks = ks[R.pocket_of(inherent + ks * Ts, half) >= 0]
        for k in ks:
            cand.setdefault(tuple(int(x) for x in k), stride)
    zero = (0,) * k_m
    if zero not in cand and R.pocket_of(inherent[None, :], half)[0] >= 0:
        cand[zero] = 1  # staying put is always a candidate when it is safe
    if not cand:
        return Schedule(
            **base,
            feasible=False,
            reason=f"no point reachable by prolonging the inherent delays lies in a "
            f"stable region with a margin of {margin_samples} sample(s)",
        )
    batch = executor is not None and sdom is None  # Re s_dom computed ahead on the workers
    given_sdom, N_search = sdom, None
    if sdom is None:
        # The search grades points at a fixed discretisation size: the one the certified engine
        # settles at on the lattice's far corner (largest delays, hardest to resolve); the final
        # point is recomputed certified.
        far = max(cand, key=sum)
        N_search = _re_sdom(system, inherent + np.array(far) * Ts, certify=True)[1].N
        sdom = lambda tau: _re_sdom(system, tau, N=N_search or None)[0]
    cache: dict = {}  # Re s_dom of the points the search consulted
    ahead: dict = {}  # Re s_dom computed ahead by the executor, not yet consulted
    served: dict = {}  # sample vector -> store key, for Re s_dom read from the store
    safe_cache: dict = {}

    def point(k):
        return inherent + np.array(k) * Ts

    def compute_ahead(ks):
        """Re s_dom of the points ``ks`` not known yet, in one map over the executor."""
        if not batch:
            return
        todo = list(dict.fromkeys(k for k in map(_whole, ks) if k not in cache and k not in ahead))
        if not todo:
            return
        taus = [point(k).tolist() for k in todo]
        keys = (
            None
            if key is None
            else [key({"what": "re_sdom", "tau": t, "N": N_search or None}) for t in taus]
        )
        got = executor.map(
            re_sdom_task,
            [(system, t, N_search or None) for t in taus],
            keys,
            codec=RE_SDOM,
            desc="schedule points graded",
        )
        in_store = getattr(executor.store, "served", ())
        for i, (k, r) in enumerate(zip(todo, got)):
            ahead[k] = float(r["re_sdom"])
            if keys is not None and keys[i] in in_store:
                served[k] = keys[i]

    def safety_ahead(ks):
        """The verdicts that :func:`safe_k` of ``ks`` needs, in one map (three or more delays)."""
        if executor is None or cheap:
            return
        inside = [k for k in map(_whole, ks) if k not in safe_cache and in_range(k)]
        if inside:
            R.prefetch(np.array([point(k) for k in inside]), half, executor, key)

    def re_of(k):
        k = _whole(k)
        if k not in cache:
            cache[k] = ahead.pop(k) if k in ahead else sdom(point(k))
        return cache[k]

    def f(k):
        return re_of(k) + w * Ts * float(np.sum(k))

    def in_range(k):
        ka = np.asarray(k)
        return bool(np.all(ka >= 0) and np.all(ka <= kmax))

    def safe_k(k):
        k = _whole(k)
        if k not in safe_cache:
            safe_cache[k] = bool(in_range(k) and R.pocket_of(point(k)[None, :], half)[0] >= 0)
        return safe_cache[k]

    def may_improve(kn, fk):
        """Whether ``kn`` may improve on ``fk`` by what is known ahead (unknown: it may)."""
        kn = _whole(kn)
        if not in_range(kn):
            return False
        v = cache.get(kn, ahead.get(kn))
        return v is None or v + w * Ts * float(np.sum(kn)) < fk - 1e-12

    def step_from(k, step):
        """The first move of ``moves`` (times ``step``) from ``k`` to a safe point of lower
        objective, or None. With an executor, the neighbours' Re s_dom are computed ahead in one
        batch, and (three or more delays) the jitter cubes of the moves up to the next one
        that may improve; the moves are then judged one by one, in order, as without one."""
        fk = f(k)
        nbrs = [k + step * d for d in moves]
        if batch:
            inside = [kn for kn in nbrs if in_range(_whole(kn))]
            compute_ahead([kn for kn in inside if safe_k(kn)] if cheap else inside)
        i = 0
        while i < len(nbrs):
            j = i
            if executor is not None and not cheap:
                while j < len(nbrs) - 1 and not may_improve(nbrs[j], fk):
                    j += 1
                safety_ahead(nbrs[i : j + 1])
            for kn in nbrs[i : j + 1]:
                if safe_k(kn) and f(kn) < fk - 1e-12:
                    return kn
            i = j + 1
        return None

    compute_ahead(cand)
    scored = sorted(cand, key=f)
    safety_ahead(scored)
    seeds = [k for k in scored if cheap or safe_k(k)][:starts]
    if not seeds:
        return Schedule(
            **base,
            feasible=False,
            graded_points=len(cache),
            reason=f"no lattice point reachable by prolonging the inherent delays is "
            f"stable with a margin of {margin_samples} sample(s)",
        )
    moves = _directions(k_m)
    best_k, best_v = None, np.inf
    for k in seeds:
        k = np.array(k)
        step = max(cand[tuple(k)] // 2, 1)
        while True:
            kn = step_from(k, step)
            if kn is not None:
                k = kn
                continue
            if step == 1:
                break
            step = max(step // 2, 1)
        if f(k) < best_v:
            best_k, best_v = k, f(k)
    tau = inherent + best_k * Ts
    verdict, _ = R.verdict(tau)
    if verdict != "stable":
        raise ConsistencyError(
            f"scheduled point {tau.tolist()} is {verdict} "
            f"({'CTCR' if cheap else 'certified roots'})"
        )
    at = _stable_point(R, system, tau, final, "scheduled point")
    q = _largest_margin(R, tau, Ts, margin_samples, margin_samples, executor, key)
    fk = min((k for k in cache if cheap or safe_cache.get(k)), key=lambda k: cache[k])
    if executor is not None and getattr(executor, "store", None) is not None:
        # What the store gave is not trusted with the answer: the values that decide it (the
        # chosen and the fastest point's Re s_dom, the verdicts of the chosen point's jitter
        # cubes) are recomputed; one that disagrees is set aside and the search runs again.
        wrong = _disproved(executor, system, N_search, point, served, (_whole(best_k), fk), cache)
        if not cheap:  # the grid's verdicts (the pocket geometry of a map is not stored)
            wrong += R.reverify(tau[None, :], q * Ts, executor)
            wrong += R.reverify(tau[None, :], (q + 1) * Ts, executor)
        if wrong:
            return schedule_delays(
                R, system, inherent, Ts, margin_samples, coarse, starts, given_sdom, delay_weight,
                box, final, executor, key, time_unit,
            )  # fmt: skip
    fastest = {
        "tau": (inherent + np.array(fk) * Ts).tolist(),
        "samples_added": list(fk),
        "re_sdom": float(cache[fk]),
        "note": "fastest safe point graded, ignoring the delay cost",
    }
    return Schedule(
        **base,
        **at,
        feasible=True,
        tau=tuple(tau.tolist()),
        samples_added=tuple(int(x) for x in best_k),
        safe_margin_samples=int(q),
        graded_points=len(cache),
        objective=float(at["re_sdom"] + w * Ts * np.sum(best_k)),
        fastest=fastest,
    )
