"""The recommendation a design ends with: what to run, how good it is, against what it is run
today, and what to watch for.

:func:`recommendation` reads a :class:`~design.grading.results.DesignResult` and the baseline
(the problem's given gain at its inherent delays, graded like any candidate by
:func:`grade_baseline`) and gives plain data: the gain (or alpha), the delays to schedule with
the samples added per line, Re s_dom and the time constant (only where the operating point is
stable), the delay margin, every constraint's value against its bound for the design and for the
baseline, and warnings where the choice is fragile: the objective tied or saturated (the
choice then fell to the tie-break on Re s_dom, :func:`design.grading.grader.tie_break`), the
optimum a coalesced root (two or more rightmost modes whose real parts agree to the tie
tolerance of the spectral abscissa, :data:`ctcr.sensitivity.TIE_TOL`), or a gain entry (or
alpha) on its bound. Every number is read from a candidate; nothing is recomputed here or in the
report. :func:`recommendation_lines` prints it (``delaysched design``); the reports lay it out on
page 1.
"""

from __future__ import annotations

import numpy as np

from ctcr.sensitivity import TIE_TOL
from problems.units import SECONDS

from design.grading.grader import evaluate_gains, grade
from design.grading.results import Candidate, DesignResult
from design.jobs.study_design import gain_text
from design.search.structure import DEFAULT_SPREAD, GainStructure

__all__ = [
    "BASELINE_LABEL",
    "BOUND_RTOL",
    "coalesced_modes",
    "grade_baseline",
    "recommendation",
    "recommendation_lines",
]

BASELINE_LABEL = "given gain at the inherent delays"

#: A free entry of K sits on its bound when it is within this fraction of its range's width of
#: it (alpha: of the alpha range's width): the searches clip to the bounds exactly, and an
#: interior optimum lies farther off than a millionth of the box.
BOUND_RTOL = 1e-6


def grade_baseline(problem, spec, executor=None) -> Candidate | None:
    """The problem's given gain held at its inherent delays, graded like any candidate (fixed
    operating point, the design's constraints and twin); None when the problem gives no gain,
    no inherent delays, or inherent delays outside the box."""
    if problem.K is None or problem.inherent is None or problem.sample_period is None:
        return None
    box = np.asarray(problem.box_list, float)
    tau = np.asarray(problem.inherent, float)
    if np.any(tau < box[:, 0] - 1e-12) or np.any(tau > box[:, 1] + 1e-12):
        return None
    settings = spec.grading_settings()
    if executor is None:
        return grade(problem, problem.K, settings, BASELINE_LABEL, at=problem.inherent)
    return evaluate_gains(
        executor, problem, [problem.K], settings, [BASELINE_LABEL], at=problem.inherent
    )[0]


def coalesced_modes(g: Candidate) -> int | None:
    """How many distinct rightmost modes (a conjugate pair counted once) of ``g``'s certified
    roots at its operating point have the dominant real part to :data:`TIE_TOL` (relative to
    1 + |Re s_dom|); None when the candidate does not hold its roots."""
    roots = (g.roots or {}).get("rightmost")
    if not roots:
        return None
    re = np.array([r[0] for r in roots], float)
    top = float(re.max())
    return int(np.sum(re >= top - TIE_TOL * (1.0 + abs(top))))


def _point(g: Candidate | None) -> dict | None:
    """The operating point of ``g`` as the recommendation shows it."""
    if g is None:
        return None
    sch = g.schedule or {}
    re = g.scheduled_re_sdom
    stable = re is not None and re < 0
    return {
        "label": g.label,
        "status": g.status.value,
        "feasible": g.feasible,
        "reason": g.reason,
        "K": g.K,
        "alpha": g.alpha,
        "tau": None if g.tau is None else list(g.tau),
        "samples_added": None
        if sch.get("samples_added") is None
        else list(sch.get("samples_added")),
        "re_sdom": re,
        "s_dom": sch.get("s_dom") if stable else None,
        "time_constant": sch.get("time_constant") if stable else None,
        "delay_margin": g.boundary_distance,
        # why there is no distance (e.g. no stability boundary in the box)
        "delay_margin_note": sch.get("boundary_note") if g.boundary_distance is None else None,
        "margin_samples": sch.get("safe_margin_samples") if g.schedulable else None,
        "inherent_verdict": g.inherent_verdict,
        "inherent_re_sdom": g.inherent_re_sdom,
        # the loop that runs (design.grading.sampled): its decay rate, and whether it grades
        "loop": g.loop,
        "sampled_rate": (g.sampled or {}).get("decay_rate_per_s"),
    }


def _structure(problem, result: DesignResult) -> GainStructure | None:
    """The free entries of the search and their bounds (None for a search over alpha or none)."""
    s = result.spec.get("search") or {}
    if "entries" not in s:
        return None
    K0 = problem.K if result.nominal.get("method", "given") == "given" else result.nominal["K"]
    if K0 is None:
        return None
    return GainStructure.resolve(
        K0,
        tuple(tuple(e) for e in s.get("entries") or ()),
        tuple(tuple(b) for b in s.get("bounds") or ()),
        s.get("spread", DEFAULT_SPREAD),
    )


def _on_bounds(problem, result: DesignResult) -> list[str]:
    """The free entries of the chosen gain (or its alpha) that sit on their bounds."""
    b = result.best
    out = []
    s = result.spec.get("search") or {}
    if b.alpha is not None and "alpha_range" in s:
        a0, a1 = s["alpha_range"]
        tol = BOUND_RTOL * max(a1 - a0, 1e-12)
        for end, name in ((a0, "lower"), (a1, "upper")):
            if abs(b.alpha - end) <= tol:
                out.append(
                    f"alpha = {b.alpha:.4g} sits on the {name} end of its range [{a0}, {a1}]"
                )
    st = _structure(problem, result)
    if st is not None:
        K = np.asarray(b.K, float)
        for (i, j), lo, hi in zip(st.entries, st.lo, st.hi):
            tol = BOUND_RTOL * max(hi - lo, 1e-12)
            for end, name in ((lo, "lower"), (hi, "upper")):
                if abs(K[i, j] - end) <= tol:
                    out.append(f"K{i}{j} = {K[i, j]:.4g} sits on its {name} bound {end:.4g}")
    return out


def _warnings(problem, result: DesignResult) -> list[str]:
    b = result.best
    u = problem.units
    out = []
    tie = (result.search or {}).get("tie_break")
    if tie and tie.get("chosen_key") == b.key:
        out.append(f"Tie-break: {tie['text']}.")
    n = coalesced_modes(b)
    if n is not None and n >= 2:
        out.append(
            f"The optimum is a coalesced root: {n} rightmost modes share Re s_dom = "
            f"{b.scheduled_re_sdom:.4g} {u.rate} (to {TIE_TOL:g} relative); Re s_dom is not smooth "
            "there, and a small change of the gain or the delays moves it at first order."
        )
    for w in _on_bounds(problem, result):
        out.append(f"A gain sits on a bound of the search: {w}; the optimum may lie beyond it.")
    return out


def recommendation(problem, result: DesignResult, baseline: Candidate | None) -> dict:
    """The recommendation of ``result`` against ``baseline`` (module docstring), plain data.

    Returns ``{"status", "message", "search", "headline", "design", "baseline",
    "constraints", "warnings", "delay_names", "sample_period"}``: ``design`` and ``baseline``
    are operating points (label, status, K, alpha, tau, samples_added, re_sdom, s_dom,
    time_constant where stable, delay_margin, margin_samples); ``constraints`` one entry per
    constraint of the design: name, unit, sense, bound, value and holds for the design and
    ``baseline_value``, ``baseline_holds``. With no design, ``design`` is None and the headline
    says why.
    """
    names = list(problem.system.names)
    Ts = problem.sample_period
    u = problem.units
    b = result.best
    rec = {
        "status": result.status.value,
        "message": result.status.message,
        "search": result.kind,
        "delay_names": names,
        "sample_period": Ts,
        "design": _point(b),
        "baseline": _point(baseline),
        "warnings": [],
        "constraints": [],
    }
    base_cons = {c["name"]: c for c in (baseline.constraints if baseline else [])}
    for c in b.constraints if b is not None else (baseline.constraints if baseline else []):
        bc = base_cons.get(c["name"], {})
        rec["constraints"].append(
            {
                "name": c["name"],
                # "state": the named state's own unit (from [units]; none without it); the
                # others as the grader spells them for seconds, in the problem's time unit
                "unit": u.state(c["name"].split(".", 1)[-1])
                if c.get("unit") == "state"
                else u.unit_of(c.get("unit", "")),
                "sense": c.get("sense", "<="),
                "bound": c["bound"],
                "value": c["value"] if b is not None else None,
                "holds": c["holds"] if b is not None else None,
                "baseline_value": bc.get("value"),
                "baseline_holds": bc.get("holds"),
            }
        )
    if b is None:
        rec["headline"] = f"No design to recommend: {result.status.message}." + (
            " The given gain at the inherent delays is shown for reference."
            if baseline is not None
            else ""
        )
        return rec
    rec["warnings"] = _warnings(problem, result)
    d = rec["design"]
    gain = f"alpha = {b.alpha:.4g} (K' = alpha K)" if b.alpha is not None else "the gain K below"
    moves = []
    for k, name in enumerate(names):
        add = d["samples_added"][k] if d["samples_added"] is not None else None
        moves.append(
            f"{name} = {d['tau'][k]:.6g} {u.time}"
            + ("" if add is None else f" (+{add} sample{'s' if add != 1 else ''})")
        )
    tc = "" if d["time_constant"] is None else f", time constant {d['time_constant']:.4g} {u.time}"
    dm = "" if d["delay_margin"] is None else f", delay margin {d['delay_margin']:.4g} {u.time}"
    how = "hold the delays at" if b.schedule.get("rule") == "fixed" else "run at"
    runs = (
        f", decay rate as it runs (sampled, with the hold) {d['sampled_rate']:.4g} {u.rate}"
        if d["loop"] == "sampled" and d["sampled_rate"] is not None
        else ""
    )
    rec["headline"] = (
        f"Use {gain} and {how} {', '.join(moves)}: Re s_dom = {d['re_sdom']:.4g} {u.rate}{tc}{dm}"
        f"{runs}."
    )
    rec["gain_text"] = gain_text(b.K, ())
    return rec


def _num(x, unit: str = "") -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, (int, float)):
        return f"{x:.4g}" + (f" {unit}" if unit else "")
    if isinstance(x, (list, tuple)):
        return "(" + ", ".join(_num(v) for v in x) + ")" if len(x) != 1 else _num(x[0], unit)
    return str(x)


def recommendation_lines(rec: dict, units=SECONDS) -> list[str]:
    """The recommendation as lines of text (what ``delaysched design`` prints first), labelled
    in the problem's ``units`` (:class:`problems.units.Units`, default seconds)."""
    out = ["Recommendation: " + rec["headline"]]
    d, base = rec["design"], rec["baseline"]
    if d is not None:
        alpha = "" if d["alpha"] is None else f" (alpha = {d['alpha']:.5g})"
        out.append(f"  gain: K = {d['K']}{alpha}")
    rows = [("", "design", "baseline (" + BASELINE_LABEL + ")")]
    pts = (d, base)

    def both(f):
        return tuple(_num(None if p is None else f(p)) for p in pts)

    t = units.time
    rows.append((f"delays ({t})", *both(lambda p: p["tau"])))
    rows.append(("samples added", *both(lambda p: p["samples_added"])))
    rows.append((f"Re s_dom ({units.rate})", *both(lambda p: p["re_sdom"])))
    rows.append((f"time constant ({t})", *both(lambda p: p["time_constant"])))
    if any(p is not None and p.get("sampled_rate") is not None for p in pts):
        rows.append(
            (f"decay rate as it runs ({units.rate})", *both(lambda p: p.get("sampled_rate")))
        )
    margin = both(lambda p: p["delay_margin"] or p["delay_margin_note"] or None)
    rows.append((f"delay margin ({t})", *margin))
    rows.append(("status", *both(lambda p: p["status"])))
    for c in rec["constraints"]:
        unit = f" ({c['unit']})" if c["unit"] else ""
        rows.append(
            (
                f"{c['name']} {c['sense']} {c['bound']:.4g}{unit}",
                f"{_num(c['value'])} ({_num(c['holds'])})",
                f"{_num(c['baseline_value'])} ({_num(c['baseline_holds'])})",
            )
        )
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    out += [f"  {a:<{w0}}  {b:<{w1}}  {c}".rstrip() for a, b, c in rows]
    out += [f"  warning: {w}" for w in rec["warnings"]]
    return out
