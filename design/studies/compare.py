""" "Schedule the delays or re-tune the gain?": the three answers side by side.

For each starting delay point (taken as the rig's inherent delays) the joint mode
(:mod:`.joint`) yields scheduling only (the given gain, delays prolonged into a pocket; Olgac,
Ergenc & Sipahi 2005), re-tuning only (Re s_dom minimised at the point itself over the free
entries: Michiels & Niculescu 2014, ch. 10), re-tuning then scheduling, and the alternation of
the two. Each row gives the delays, the gain's free entries, Re s_dom (certified), the stable
pocket area of the gain's exact map, the twin's RMS tracking error per tracked state there
(``tracking_rms``; the states and their units under ``tracked``) and the time taken.

The joint mode's own answer is the feasible route with the lowest certified Re s_dom at its
operating point (``joint_winner`` marks that row); ``answer`` is one sentence, built from the
rows, that answers the question for every start.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from design.execution.pool import Executor
from design.grading.verify import json_safe
from design.nominal.result import NominalDesign
from design.scheduling.regions import map_regions
from design.search.base import SearchContext
from design.search.joint import Joint, joint_routes
from design.twin import simulate, tracked_states

__all__ = ["schedule_or_retune"]


def _twin(problem, K, tau, duration, units: dict):
    """The twin's RMS tracking error per tracked state at ``tau`` (None: nothing to run or the
    run diverged); ``units`` receives each tracked state's unit."""
    if tau is None or not tracked_states(problem):
        return None
    r = simulate(problem, K, at=tuple(tau), scenario="tracking", duration=duration)
    units.update(zip(r.state_names, r.state_units))
    if r.tracking is None:
        return None
    return {n: r.tracking.rms[n] for n in r.tracked}


def schedule_or_retune(problem, spec, points, workers: int = 1, optima=None, executor=None):
    """Rows of the comparison for each ``(name, tau)`` in ``points`` (plain data).

    ``problem`` is a feedback-form problem whose gain ``problem.K`` is the one to schedule;
    ``spec`` a DesignSpec whose search has the free ``entries`` (bounds default from the gain),
    ``starts``, ``seed``, ``track`` and ``alternations`` (a :class:`~design.search.joint.Joint`,
    or an abscissa search's settings read as one), with ``margin_samples`` and
    ``twin_duration``. The re-tuning's starts run on ``executor`` (default: ``workers`` local
    processes). ``optima``, a dict if given, receives for each start name the re-tuning's
    distinct certified multistart optima, best first, as ``(label, K, RootsResult)`` (not JSON;
    for instance as extra candidates of a Pareto front).
    """
    if executor is None:
        with Executor(workers=workers) as ex:
            return schedule_or_retune(problem, spec, points, workers, optima, ex)
    s = spec.search
    joint = Joint(
        entries=s.entries,
        bounds=getattr(s, "bounds", ()),
        spread=getattr(s, "spread", Joint.spread),
        starts=getattr(s, "starts", Joint.starts),
        seed=getattr(s, "seed", Joint.seed),
        track=getattr(s, "track", Joint.track),
        alternations=getattr(s, "alternations", Joint.alternations),
    )
    entries = joint.entries
    out = []
    units: dict = {}
    for name, tau in points:
        t0 = time.perf_counter()
        p = replace(problem, inherent=tuple(float(t) for t in tau))
        ctx = SearchContext(
            problem=p,
            K=p.K,
            spec=spec,
            nominal=NominalDesign("given", p.K, np.linalg.eigvals(p.system.delay_free)),
            executor=executor,
        )
        res = joint_routes(ctx, joint)
        ab = res.retune
        entries = tuple(tuple(e) for e in ab["entries"])
        if optima is not None:
            optima[name] = _optima(res.runs)
        rows = []
        # Re-tuning only: the multistart optimum at the point itself, no scheduling.
        rows.append(
            {
                "route": "retune only",
                "tau": list(tau),
                "K": ab["K"],
                "re_sdom": ab["re_sdom"],
                "stable_area": None,
                "pocket_area": None,
                "pockets": None,
                "samples_added": [0] * len(tau),
                "seconds": ab["seconds"],
                "feasible": ab["status"] == "ok",
            }
        )
        for r in res.routes:
            rows.append(
                {
                    "route": ROUTES[r["route"]],
                    "joint_winner": r["route"] == res.winner,
                    "tau": r.get("tau"),
                    "K": r.get("K"),
                    "re_sdom": r.get("re_sdom"),
                    "stable_area": r.get("stable_area"),
                    "pocket_area": r.get("pocket_area"),
                    "pockets": r.get("pockets"),
                    "samples_added": r.get("samples_added"),
                    "safe_margin_samples": r.get("safe_margin_samples"),
                    "seconds": r.get("seconds"),
                    "feasible": r.get("feasible"),
                    "reason": r.get("reason", ""),
                }
            )
        for row in rows:
            if row["K"] is None or row["tau"] is None:
                row["tracking_rms"] = None
                continue
            K = np.array(row["K"])
            if row["stable_area"] is None or row["pocket_area"] is None:
                R = map_regions(p.with_gain(K, 1.0).system, p.box_list)
                k = int(R.pocket_of(np.array([row["tau"]]), 0.0)[0])
                row["stable_area"] = R.measure
                row["pockets"] = R.count
                row["pocket_area"] = (
                    R.pocket_measures[k] if k >= 0 and R.measure_unit is not None else None
                )
            row["tracking_rms"] = _twin(p, K, row["tau"], spec.twin_duration, units)
            row["free_entries"] = [float(K[i, j]) for i, j in entries]
        out.append(
            {
                "start": name,
                "inherent": list(tau),
                "winner": ROUTES.get(res.winner, res.winner),
                "joint_status": res.status,
                "joint_seconds": res.seconds,
                "rows": rows,
                "seconds": time.perf_counter() - t0,
            }
        )
    return json_safe(
        {
            "points": out,
            "entries": [list(e) for e in entries],
            "tracked": [{"name": n, "unit": units.get(n, "")} for n in tracked_states(problem)],
            "answer": answer(out),
            "seconds_meaning": SECONDS,
        }
    )


def _optima(runs) -> list:
    """Distinct certified per-start optima of the re-tuning's descents, best first, with their
    roots."""
    got = []
    for i, s in enumerate(runs):
        roots = s["roots"][0] if s.get("roots") else None
        if s.get("certified") and roots is not None and s.get("value") is not None:
            got.append((float(s["value"]), i, np.array(s["K"], float), roots))
    got.sort(key=lambda g: g[0])
    out, seen = [], []
    for v, i, K, roots in got:
        if not any(abs(v - u) < 1e-3 for u in seen):
            seen.append(v)
            label = (
                "re-tuned: best multistart optimum"
                if not out
                else f"re-tuned: multistart optimum of start {i}"
            )
            out.append((label, K, roots))
    return out


#: Route keys of :func:`design.search.joint.joint_routes` as the comparison names them.
ROUTES = {
    "schedule": "schedule only",
    "retune": "joint: retune, then schedule",
    "alternate": "joint: alternate",
}

SECONDS = (
    "time taken: retune only, the multistart search at the point; schedule only, the map "
    "and the schedule of the given gain; retune then schedule, the search plus the map and "
    "schedule of the retuned gain; alternate, the alternation after that; the whole joint "
    "mode (all routes and the winner's verification) is given per start"
)


def _best(rows, pick):
    ok = [r for r in rows if pick(r) and r.get("feasible") and r.get("re_sdom") is not None]
    return min(ok, key=lambda r: r["re_sdom"]) if ok else None


def answer(points) -> str:
    """One sentence answering "schedule the delays or re-tune the gain?" from the rows."""
    parts, verdicts = [], set()
    for pt in points:
        rows = pt["rows"]
        sch = _best(rows, lambda r: r["route"] == "schedule only")
        ret = _best(rows, lambda r: r["route"] == "retune only")
        joint = _best(rows, lambda r: r.get("joint_winner"))
        best = _best(rows, lambda r: True)
        if best is None:
            parts.append(f"from {pt['start']} no route gives a stable design")
            continue
        moved = any(abs(a - b) > 1e-12 for a, b in zip(best["tau"], pt["inherent"]))
        if best["route"] == "schedule only":
            word = "scheduling the delays"
        elif best["route"] == "retune only" or not moved:
            word = "re-tuning the gain"
        else:
            word = "re-tuning the gain and then scheduling the delays"
        verdicts.add(word)
        txt = f"from {pt['start']} {word} wins, Re s_dom {best['re_sdom']:.4g} 1/s" + (
            f" against {sch['re_sdom']:.4g} 1/s by scheduling only"
            if sch
            else " (scheduling only finds no safe point)"
        )
        if sch and best is not sch and sch["re_sdom"] < 0:
            txt += f" ({best['re_sdom'] / sch['re_sdom']:.3g} times the decay rate)"
        if joint is not None and ret is not None and joint["re_sdom"] >= ret["re_sdom"] - 1e-9:
            txt += ", and the joint mode adds nothing to re-tuning at the point"
        parts.append(txt)
    lead = (
        {
            "scheduling the delays": "Schedule the delays",
            "re-tuning the gain": "Re-tune the gain",
            "re-tuning the gain and then scheduling the delays": "Re-tune the gain, then schedule",
        }.get(verdicts.pop(), "")
        if len(verdicts) == 1
        else "It depends on the start"
    )
    return f"{lead}: " + "; ".join(parts) + "."
