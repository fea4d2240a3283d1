"""Speed against delay margin: the epsilon-constraint front at a fixed operating point.

At a delay point tau0 the gain that pushes the rightmost roots furthest left is rarely the one
whose stable box about tau0 is largest (:mod:`design.grading.margin`: the half-width of the
largest stable max-norm box, exact from the CTCR curves). The front between the two is traced
by the epsilon-constraint method (Haimes, Lasdon & Wismer 1971; Miettinen 1999, ch. 3.2):

1. the speed optimum: the certified epigraph descent of Re s_dom from the start gain
   (:func:`design.search.epigraph.descend`); its margin r_a;
2. the margin optimum: the descent of ``-r(k)`` from there (the gain kept stable), reaching
   r_top, at most the reach of the margin look-up (the whole analysis box seen from tau0: a
   margin that large is reported as reaching it);
3. floors b between them, each the middle of the widest margin gap between two neighbours on
   the front so far, and the descent of Re s_dom subject to ``r(k) >= b`` (the margin's
   linearised pieces in the NLP, every step accepted on the exact margin, crossing points looked
   for up to :data:`LOOKAHEAD` times the reach), started from the wider neighbour, which meets
   the floor: the sweep is warm-started along the front and every start feasible (see
   :func:`margin_sweep` for a start that cannot move).

Every point is certified: its rightmost roots by the certified engine (the descent's), its
margin recomputed exactly at the final gain. The front is the non-dominated set of
(Re s_dom, -margin), both minimised.
"""

from __future__ import annotations

import time

import numpy as np

from design.grading.margin import default_reach, gain_margin
from design.search.epigraph import descend

__all__ = ["margin_sweep", "non_dominated_pairs"]

#: Failed trust-region reductions a floor's descent tolerates at a tie of the rightmost roots
#: (the descent's default is 2): a sweep point starts at the previous optimum, often a tie, where
#: the first NLP steps are too long for the tracked roots (an untracked real root overtakes);
#: four reductions shrink the region by 0.3^4 ~ 1/120 before giving up.
STALLS = 4
#: The floors' descents look for crossing points this many times the reach away: a gain whose
#: margin reaches the reach (the whole box stable about the point) still has a nearest crossing
#: point, and its gradient, for the NLP's linearised floor (with none the NLP steps blind and
#: the exact check refuses step after step); the records keep the reach.
LOOKAHEAD = 2.0


def non_dominated_pairs(xy) -> list:
    """Indices of the points not dominated in (x, y), both minimised, by increasing x; of equal
    points the first only."""
    xy = [tuple(map(float, p)) for p in xy]
    out = []
    for i, (x, y) in enumerate(xy):
        dom = any(
            (a <= x and b <= y and (a < x or b < y)) or ((a, b) == (x, y) and j < i)
            for j, (a, b) in enumerate(xy)
            if j != i
        )
        if not dom:
            out.append(i)
    return sorted(out, key=lambda i: xy[i][0])


def _record(problem, d, source, floor, tau, reach, t0) -> dict:
    m = gain_margin(problem, d.K, tau, reach=reach)  # recomputed: the exact margin at K
    return {
        "source": source,
        "floor": floor,
        "K": d.K.tolist(),
        "re_sdom": float(d.value),
        "certified": bool(d.certified),
        "delay_margin": float(m.value),
        "margin_capped": bool(m.capped),
        "margin_verdict": m.verdict,
        "nearest_crossing": list(m.pieces[0].tau) if m.pieces else None,
        "status": d.status,
        "rounds": d.rounds,
        "seconds": time.perf_counter() - t0,
        "_roots": d.roots[0],
    }


def _front_of(recs) -> list:
    """Indices of the certified, stable records not dominated in (Re s_dom, -margin)."""
    ok = [i for i, r in enumerate(recs) if r["certified"] and r["re_sdom"] < 0]
    nd = non_dominated_pairs([(recs[i]["re_sdom"], -recs[i]["delay_margin"]) for i in ok])
    return [ok[j] for j in nd]


def margin_sweep(
    problem,
    K,
    st,
    tau,
    points: int = 10,
    reach=None,
    track: int = 4,
    rounds: int = 30,
    max_descents=None,
) -> list:
    """The certified records of the speed-against-margin sweep at ``tau`` (module docstring),
    each a plain dict (``source``, ``floor``, ``K``, ``re_sdom``, ``certified``,
    ``delay_margin``, ``margin_capped``, ...) with its certified roots under ``"_roots"``.

    The floors are placed where the front needs them: while the non-dominated points are fewer
    than ``points``, the widest margin gap between two neighbours on the front is split by a
    floor at its middle, solved from the wider neighbour (which meets it: a warm, feasible
    start) or, where that descent cannot leave its start (a local minimum of Re s_dom whose
    margin exceeds the floor, or a tie the epigraph model mis-predicts), from the faster
    neighbour (the floor restored first); a gap neither closes is left (the front is locally
    disconnected there). At most ``max_descents`` (default ``2 points``) floors' descents run;
    ``rounds`` caps each descent's trust-region rounds."""
    tau = tuple(float(t) for t in tau)
    R = default_reach(problem, tau) if reach is None else float(reach)
    box = (st.entries, [tau], st.lo, st.hi, st.w)
    budget = 2 * points if max_descents is None else int(max_descents)
    t0 = time.perf_counter()
    da = descend(problem, K, *box, track=track)
    fast = _record(problem, da, "speed optimum", None, tau, R, t0)
    t0 = time.perf_counter()
    dm = descend(
        problem,
        da.K,
        *box,
        track=track,
        rounds=rounds,
        margin={"maximise": True, "reach": R},
        start_roots=list(da.roots),
    )
    wide = _record(problem, dm, "margin optimum", None, tau, R, t0)
    recs, descents = [wide, fast], 2
    r_a, r_top = fast["delay_margin"], wide["delay_margin"]
    if points <= 2 or r_top <= r_a * (1 + 1e-6):
        return recs

    def floor_from(d, rec, b):
        t0 = time.perf_counter()
        out = descend(
            problem,
            d.K if hasattr(d, "K") else np.array(rec["K"]),
            *box,
            track=track,
            rounds=rounds,
            margin={"floor": float(b), "reach": LOOKAHEAD * R},
            start_roots=[rec["_roots"]],
            max_stalls=STALLS,
        )
        return out, _record(problem, out, "floor", float(b), tau, R, t0)

    def meets(rec, b) -> bool:
        return rec["certified"] and rec["delay_margin"] >= b * (1 - 1e-6)

    def stuck(rec, start) -> bool:
        # the descent left the start where it was: no certified progress under the floor
        return np.allclose(rec["K"], start["K"], rtol=1e-9, atol=1e-12)

    tried = set()
    while descents < budget:
        front = sorted(_front_of(recs), key=lambda i: -recs[i]["delay_margin"])
        if len(front) >= points:
            break
        gaps = [
            (recs[i]["delay_margin"] - recs[j]["delay_margin"], i, j)
            for i, j in zip(front, front[1:])
            if (i, j) not in tried
            and recs[i]["delay_margin"] > recs[j]["delay_margin"] * (1 + 1e-6)
        ]
        if not gaps:
            break
        _, i, j = max(gaps)
        tried.add((i, j))
        mid = 0.5 * (recs[i]["delay_margin"] + recs[j]["delay_margin"])
        _, rec = floor_from(None, recs[i], mid)  # from the wider neighbour: its floor is met
        descents += 1
        if stuck(rec, recs[i]) and descents < budget:
            # from the faster neighbour instead (its floor missed: the descent restores it
            # first); kept where it meets the floor
            _, rec2 = floor_from(None, recs[j], mid)
            descents += 1
            if meets(rec2, mid):
                rec = rec2
        recs.append(rec)
    return recs
