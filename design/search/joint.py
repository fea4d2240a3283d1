"""The ``joint`` design mode: the gain and the scheduled delays together.

Three routes from the same start gain K0 and inherent delays tau_0, each ending at an operating
point on the sample grid (tau = tau_0 + k Ts, never shorter than tau_0) that keeps the
whole-sample margin inside a pocket of the exact CTCR map of its gain (Olgac, Ergenc & Sipahi
2005, delay scheduling):

- ``schedule``: keep K0, schedule the delays (the workbench's original answer);
- ``retune``: minimise Re s_dom at tau_0 over the free entries (multistart, :mod:`.abscissa`),
  then schedule that gain;
- ``alternate``: from the retuned gain, re-tune at the scheduled point, map and reschedule,
  until the operating point repeats or stops improving (block coordinate descent on
  (K, tau); every iterate is a complete, verified design).

The result says which route won (lowest certified Re s_dom at its operating point) and verifies
the winner (:func:`design.grading.verify.verify_gain`).

References
----------
N. Olgac, A. F. Ergenc, R. Sipahi, J. Vibration and Control 11, 2005 (delay scheduling).
W. Michiels, S.-I. Niculescu, Stability, Control, and Computation for Time-Delay Systems, 2nd ed.,
SIAM, 2014, ch. 10.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from ctcr.errors import InputError
from ctcr.roots import rightmost_roots
from ctcr.stability_map import stability_map

from design.search.abscissa import abscissa_search, default_bounds
from design.grading.certify import augmented_roots, certified_abscissa, polish_bordered
from design.search.epigraph import descend
from design.grading.verify import json_safe, verify_gain

__all__ = ["JointResult", "joint_search", "schedule_route"]


@dataclass(frozen=True)
class JointResult:
    """All routes with their operating points, the winner and its verification."""

    routes: tuple  # dicts: route, K, tau, samples_added, re_sdom, area, ...
    winner: str
    verification: dict
    retune: dict  # the multistart abscissa result at the inherent delays
    seconds: float
    status: str
    # the AbscissaResult behind ``retune`` (its certified roots per start; not JSON)
    abscissa: object = field(default=None, repr=False)

    def to_dict(self) -> dict:
        nulls: list = []
        out = json_safe(
            {
                "kind": "joint",
                "status": self.status,
                "winner": self.winner,
                "routes": list(self.routes),
                "verification": self.verification,
                "retune": self.retune,
                "seconds": self.seconds,
            },
            "",
            nulls,
        )
        out["nulls"] = nulls
        return out


def _roots_at(problem, K, hint=None):
    """``tau -> RootsResult``: the engine at a fixed discretisation size, certified by its count,
    with ``hint``'s roots merged in (bordered Newton) where the count disagrees (near ties)."""
    system = problem.with_gain(K, 1.0).system
    # One discretisation size for every point: the one at which the engine's rightmost roots
    # stop moving at the box's far corner (largest delays: the hardest to resolve), as the
    # schedule does; certification is the count's business, so no growth to the cap near ties.
    far = tuple(float(x) for x in problem.box[1])
    N = rightmost_roots(system, far, count=4, certify=False).N or None
    if hint is not None and hint.N and N:
        N = max(N, int(hint.N))

    def at(tau):
        r = rightmost_roots(system, tau, count=8, N=N)
        if not r.certified and hint is not None:
            r = augmented_roots(problem, K, tau, r, hint.roots)
        if not r.certified:
            r = certified_abscissa(problem, K, tau, 8, N, thorough=False)
        return r

    def quick(tau):
        """Re s_dom for the lattice search: uncertified engine roots and the polished hints."""
        r = rightmost_roots(system, tau, count=4, N=N, certify=False)
        best = float(r.dominant.real)
        if hint is not None:
            for z in hint.roots[:8]:
                if z.imag >= 0:
                    zz, converged = polish_bordered(system, tau, z)
                    if converged and np.isfinite(zz) and abs(zz - z) < 1.0:
                        best = max(best, float(zz.real))
        return best

    return at, quick


def schedule_route(problem, K, margin: int, label: str, hint=None, t0=None) -> dict:
    """Map gain ``K``, schedule from the inherent delays, certify the operating point."""
    from design.scheduling.schedule import schedule_delays

    t0 = time.perf_counter() if t0 is None else t0
    sysK = problem.with_gain(K, 1.0).system
    m = stability_map(sysK, problem.box_list)
    out = {
        "route": label,
        "K": np.asarray(K).tolist(),
        "stable_area": m.stable_area,
        "pockets": len(m.pockets),
        "feasible": False,
        "tau": None,
        "re_sdom": None,
    }
    if not m.pockets:
        out["reason"] = "no stable pocket in the box"
    else:
        at, quick = _roots_at(problem, K, hint)
        got = {}

        def final(tau):
            got["r"] = at(tau)
            return float(got["r"].dominant.real), got["r"]

        s = schedule_delays(
            m,
            sysK,
            problem.inherent,
            problem.sample_period,
            margin_samples=margin,
            sdom=quick,
            final=final,
        )
        out["reason"] = s.reason
        if s.feasible:
            r = got["r"]
            out.update(
                feasible=bool(r.certified),
                tau=list(s.tau),
                samples_added=list(s.samples_added),
                re_sdom=float(r.dominant.real),
                certified=bool(r.certified),
                pocket_area=m.pockets[s.pocket].area,
                safe_margin_samples=s.safe_margin_samples,
                boundary_distance=s.boundary_distance,
                graded_points=s.graded_points,
            )
            if not r.certified:
                out["reason"] = "rightmost roots at the scheduled point not certified"
            out["_roots"], out["_map"] = r, m
    out["seconds"] = time.perf_counter() - t0
    return out


def joint_search(problem, K, spec, workers: int = 1) -> JointResult:
    """Compare scheduling only, re-tuning then scheduling, and alternating (module doc)."""
    t_all = time.perf_counter()
    K = np.asarray(K, float)
    margin = spec.margin_samples
    base = schedule_route(problem, K, margin, "schedule")
    if base["pockets"] == 0:
        raise InputError(
            "controller.K",
            K.tolist(),
            "no point of the delay box is stable with "
            "the start gain (its CTCR map has no pocket): nothing to start from",
        )
    inherent = tuple(problem.inherent)
    t1 = time.perf_counter()
    rspec = replace(spec, points=(("inherent", inherent),))
    ab = abscissa_search(problem, K, rspec, workers, verify=False)
    ret = schedule_route(problem, ab.K, margin, "retune", hint=ab.roots[0], t0=t1)
    ret["re_sdom_at_inherent"] = ab.re_sdom
    routes = [base, ret]
    # Alternate: re-tune at the operating point, reschedule; stop on a repeat or no progress.
    entries = tuple(tuple(e) for e in spec.entries)
    if spec.bounds:
        lo, hi = (np.array(v, float) for v in zip(*spec.bounds))
        w = np.maximum(0.5 * (hi - lo), 1e-12)
    else:
        lo, hi, w = default_bounds(K, entries, spec.spread)
    cur, seen, history = ret, {tuple(ret["tau"] or ())}, []
    t2 = time.perf_counter()
    best_alt, last_fail = None, None
    tuned_at = inherent
    for _ in range(spec.alternations):
        if not cur["feasible"]:
            break
        if np.allclose(cur["tau"], tuned_at):
            history.append(
                {
                    "stop": "the schedule keeps the point the gain was tuned at: "
                    "re-tuning there again cannot improve it"
                }
            )
            break
        tuned_at = tuple(cur["tau"])
        d = descend(
            problem,
            np.array(cur["K"]),
            entries,
            [tuned_at],
            lo,
            hi,
            w,
            track=spec.track,
            start_roots=[cur["_roots"]],
        )
        nxt = schedule_route(problem, d.K, margin, "alternate", hint=d.roots[0], t0=t2)
        history.append(
            {
                "tuned_at": cur["tau"],
                "re_sdom_tuned": d.value,
                "tau": nxt["tau"],
                "re_sdom": nxt["re_sdom"],
            }
        )
        if not nxt["feasible"]:
            last_fail = nxt
            break
        if best_alt is None or nxt["re_sdom"] < best_alt["re_sdom"]:
            best_alt = nxt
        if tuple(nxt["tau"]) in seen or nxt["re_sdom"] > cur["re_sdom"] - 1e-6:
            cur = nxt
            break
        seen.add(tuple(nxt["tau"]))
        cur = nxt
    if best_alt is None and last_fail is not None:
        best_alt = last_fail
    if best_alt is not None:
        best_alt = dict(best_alt, history=history, seconds=time.perf_counter() - t2)
        routes.append(best_alt)
    else:
        routes.append(
            {
                "route": "alternate",
                "feasible": False,
                "tau": None,
                "re_sdom": None,
                "reason": "; ".join(h.get("stop", "") for h in history)
                or "the retuned gain has no schedulable point",
                "history": history,
                "seconds": time.perf_counter() - t2,
            }
        )
    feas = [r for r in routes if r["feasible"]]
    if not feas:
        status, winner, ver = "no schedulable design", "", {}
    else:
        win = min(feas, key=lambda r: r["re_sdom"])
        winner = win["route"]
        ver = verify_gain(
            problem,
            np.array(win["K"]),
            win["tau"],
            win["_roots"],
            margin_samples=margin,
            twin_duration=spec.twin_duration,
            constraints=spec.constraints,
            smap=win["_map"],
        )
        status = "ok" if ver["ok"] else "verification failed"
    for r in routes:
        r.pop("_roots", None)
        r.pop("_map", None)
    return JointResult(
        routes=tuple(routes),
        winner=winner,
        verification=ver,
        retune=ab.to_dict(),
        seconds=time.perf_counter() - t_all,
        status=status,
        abscissa=ab,
    )
