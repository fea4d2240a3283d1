"""The ``[design]`` table of a problem file, validated into a :class:`DesignSpec`.

Every key, with an example value::

    [design]
    choose = "objective"              # objective | re_sdom | area: rule for the best candidate
    [design.nominal]                  # given | lqr | place | lmi (see design.nominal.gains)
    method = "given"
    [design.search]
    kind = "alpha"                    # alpha | structured | abscissa | joint | none
    alpha_range = [0.02, 1.0]         # alpha search: K' = alpha K
    alpha_grid = 20
    refine = 6                        # golden-section steps around the best grid alpha
    entries = [[0, 0], [0, 2], [1, 1], [1, 3]]      # structured search: free entries of K
    bounds = [[1.0, 60.0], [0.0, 3.0], [1.0, 120.0], [0.0, 3.0]]
    budget = 48                       # candidate evaluations of the global stage
    seed = 0
    casadi = true                     # CasADi refinement of the best structured gain
    method = "two_stage"              # structured: two_stage (default: evolution at a reduced
                                      #   budget, then feasible area ascent) | evolution |
                                      #   gradient (area ascent alone); bounds optional for
                                      #   two_stage and gradient: k0 +- 2 max(|k0|, 0.1 row max)
    starts = 8                        # structured (gradient), abscissa, joint: multistart size
    global_budget = 16                # structured, two_stage: grades of the evolution stage
                                      #   (default half the budget; the rest for the ascents)
    ascents = 2                       # structured, two_stage: feasible ascents from the best
                                      #   distinct gains of the evolution stage
    points = ["P5"]                   # abscissa/joint: delay points (names of analysis.points
                                      # or [tau1, tau2]); default the inherent delays
    spread = 2.0                      # abscissa/joint default bounds
                                      #   k0 +- spread max(|k0|, sqrt(r_i c_j))
    track = 4                         # roots tracked per point by the epigraph NLP at first
    alternations = 4                  # joint: re-tune / reschedule rounds at most
    [design.objective]                # weights of the maximised score
    area = 1.0                        # stable-pocket area in the box (s^2)
    pockets = 0.0                     # per pocket
    schedulable = 0.0                 # bonus when the inherent delays can be scheduled
    [design.constraints]
    tracking_rms = { x = 0.011, theta = 0.02 }   # per state name, state units, on the twin at
                                      #   the scheduled point (design.grading.performance;
                                      #   tracking_rms_x, tracking_rms_theta: former aliases)
    tracking_peak = { x = 0.03 }
    max_re_sdom = -0.05               # 1/s, ceiling on Re s_dom at the scheduled point
    settling_time = 3.0               # s after an impulse disturbance
    hinf = 10.0                       # H-infinity norm, plant inputs -> states
    [design.schedule]
    margin_samples = 2
    delay_weight = 0.01               # 1/s of Re s_dom per s of added delay (default: scale-free,
                                      # see design.scheduling.schedule.default_delay_weight)
    [design.twin]
    duration = 6.0                    # s of tracking on the twin per candidate (default: 6 s
                                      # on the cart-pendulum's twin, the paper's; on the linear
                                      # twin the run `simulate` makes, simulation.duration or 10 s)
"""

from __future__ import annotations

from dataclasses import dataclass, field


from ctcr.errors import InputError
from ctcr.system import check_number as _num
from problems.performance import tracking_aliases
from problems.schema import DESIGN_KEYS

__all__ = ["DesignSpec", "parse_design"]

_KEYS = DESIGN_KEYS  # one schema for the problem file: problems.schema


@dataclass(frozen=True)
class DesignSpec:
    choose: str = "objective"
    nominal: dict = field(default_factory=lambda: {"method": "given"})
    kind: str = "none"
    alpha_range: tuple = (0.02, 1.0)
    alpha_grid: int = 20
    refine: int = 6
    entries: tuple = ()
    bounds: tuple = ()
    budget: int = 48
    seed: int = 0
    casadi: bool = True
    method: str = "two_stage"  # structured: two_stage | evolution (DE + NM) | gradient
    starts: int = 8  # structured, gradient: multistart count
    global_budget: int | None = None  # structured, two_stage: grades of the evolution stage
    ascents: int = 2  # structured, two_stage: feasible ascents
    weights: dict = field(default_factory=lambda: {"area": 1.0, "pockets": 0.0, "schedulable": 0.0})
    constraints: dict = field(default_factory=dict)
    margin_samples: int = 2
    twin_duration: float = 6.0
    delay_weight: float | None = None
    points: tuple = ()  # ((name, (tau1, tau2)), ...); empty: the inherent delays
    spread: float = 2.0
    track: int = 4
    alternations: int = 4

    def resolve_points(self, problem) -> list:
        """The delay points of the abscissa/joint modes: the given ones or the inherent delays."""
        if self.points:
            return [(n, tuple(t)) for n, t in self.points]
        if problem.inherent is None:
            raise InputError(
                "design.search.points",
                None,
                "no points given and the problem has no inherent delays",
            )
        return [("inherent", tuple(problem.inherent))]

    def grading_settings(self) -> dict:
        """What a candidate's grade depends on besides the gain (part of its cache key)."""
        return {
            "weights": self.weights,
            "constraints": self.constraints,
            "margin_samples": self.margin_samples,
            "twin_duration": self.twin_duration,
            "delay_weight": self.delay_weight,
        }


def _int(v, f, lo=0):
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise InputError(f, v, f"must be a whole number >= {lo}")
    return int(v)


def _table(d, name):
    t = d.get(name, {})
    if not isinstance(t, dict):
        raise InputError(f"design.{name}", t, "must be a table")
    for k in t:
        if name in _KEYS and k not in _KEYS[name]:
            raise InputError(
                f"design.{name}.{k}",
                t[k],
                f"unknown key; allowed: {', '.join(sorted(_KEYS[name]))}",
            )
    return t


def parse_design(problem) -> DesignSpec:
    """The validated design spec of ``problem`` (defaults where the table is silent)."""
    d = problem.design or {}
    for k in d:
        if k not in _KEYS[""]:
            raise InputError(
                f"design.{k}", d[k], f"unknown key; allowed: {', '.join(sorted(_KEYS['']))}"
            )
    choose = d.get("choose", "objective")
    if choose not in ("objective", "re_sdom", "area"):
        raise InputError("design.choose", choose, "must be objective, re_sdom or area")
    nominal = _table(d, "nominal") or {"method": "given"}
    s = _table(d, "search")
    kind = s.get("kind", "none")
    if kind not in ("alpha", "structured", "abscissa", "joint", "none"):
        raise InputError(
            "design.search.kind", kind, "must be alpha, structured, abscissa, joint or none"
        )
    ar = s.get("alpha_range", [0.02, 1.0])
    if not (isinstance(ar, list) and len(ar) == 2):
        raise InputError("design.search.alpha_range", ar, "must be [min, max]")
    a0 = _num(ar[0], "design.search.alpha_range", positive=True)
    a1 = _num(ar[1], "design.search.alpha_range", positive=True)
    if a0 > a1:
        raise InputError("design.search.alpha_range", ar, "min is above max")
    if a1 > 1:
        raise InputError("design.search.alpha_range", ar, "alpha must lie in (0, 1]")
    method = s.get("method", "two_stage")
    if method not in ("evolution", "gradient", "two_stage"):
        raise InputError("design.search.method", method, "must be evolution, gradient or two_stage")
    entries, bounds = _entries_bounds(problem, s, kind)
    points = _points(problem, s.get("points"))
    spread = _num(s.get("spread", 2.0), "design.search.spread", positive=True)
    o = _table(d, "objective")
    weights = {"area": 1.0, "pockets": 0.0, "schedulable": 0.0}
    for k, v in o.items():
        weights[k] = _num(v, f"design.objective.{k}")
    c = tracking_aliases(_table(d, "constraints"), problem.state_names)  # former keys as tables
    cons = {}
    for k, v in c.items():
        if k in ("tracking_rms", "tracking_peak"):  # per state name, see problems.performance
            from problems.performance import parse_state_table

            cons[k] = parse_state_table(v, problem.state_names, f"design.constraints.{k}")
        else:
            cons[k] = _num(v, f"design.constraints.{k}", positive=(k != "max_re_sdom"))
    sc = _table(d, "schedule")
    tw = _table(d, "twin")
    return DesignSpec(
        choose=choose,
        nominal=nominal,
        kind=kind,
        alpha_range=(a0, a1),
        alpha_grid=_int(s.get("alpha_grid", 20), "design.search.alpha_grid", 2),
        refine=_int(s.get("refine", 6), "design.search.refine", 0),
        entries=entries,
        bounds=bounds,
        budget=_int(s.get("budget", 48), "design.search.budget", 1),
        seed=_int(s.get("seed", 0), "design.search.seed"),
        casadi=bool(s.get("casadi", True)),
        method=method,
        starts=_int(s.get("starts", 8), "design.search.starts", 1),
        weights=weights,
        global_budget=(
            None
            if "global_budget" not in s
            else _int(s["global_budget"], "design.search.global_budget", 1)
        ),
        ascents=_int(s.get("ascents", 2), "design.search.ascents", 1),
        constraints=cons,
        margin_samples=_int(sc.get("margin_samples", 2), "design.schedule.margin_samples"),
        twin_duration=_num(
            tw.get("duration", _default_twin_duration(problem)),
            "design.twin.duration",
            positive=True,
        ),
        delay_weight=(
            None
            if "delay_weight" not in sc
            else _num(sc["delay_weight"], "design.schedule.delay_weight", nonneg=True)
        ),
        points=points,
        spread=spread,
        track=_int(s.get("track", 4), "design.search.track", 1),
        alternations=_int(s.get("alternations", 4), "design.search.alternations", 1),
    )


def _default_twin_duration(problem) -> float:
    """Seconds of twin per candidate when ``design.twin.duration`` is silent: the paper's 6 s on
    the cart-pendulum's twin; on the linear twin the length of the run ``simulate`` makes (the
    problem's ``simulation.duration``), so that a tracking bound set from ``simulate`` is checked
    over the same window (6 s of a 40 s run with a 5 s transient would score 1 s of a 20 s-period
    reference)."""
    if problem.model == "cart_pendulum" or getattr(problem, "form", None) != "feedback":
        return 6.0
    from design.twin.linear import default_duration

    return default_duration(problem)


def _entries_bounds(problem, s, kind):
    """Free entries of K and their bounds; bounds may be omitted (defaults from K0)."""
    needs = kind in ("structured", "abscissa", "joint")
    if not (needs or "entries" in s):
        return (), ()
    if problem.K0 is None:
        raise InputError(
            "design.search.entries",
            s.get("entries"),
            f"a {kind} search needs a gain K in the problem",
        )
    p, n = problem.K0.shape
    ent = s.get("entries")
    if not isinstance(ent, list) or not ent:
        raise InputError("design.search.entries", ent, "must list [row, col] pairs of K")
    for q, e in enumerate(ent):
        if (
            not isinstance(e, list)
            or len(e) != 2
            or not all(isinstance(i, int) and not isinstance(i, bool) for i in e)
            or not (0 <= e[0] < p and 0 <= e[1] < n)
        ):
            raise InputError(
                f"design.search.entries[{q}]",
                e,
                f"each entry must be [row, col] inside K ({p}x{n})",
            )
    if len({tuple(e) for e in ent}) != len(ent):
        raise InputError("design.search.entries", ent, "lists an entry twice")
    entries = tuple(tuple(e) for e in ent)
    bnd = s.get("bounds")
    if bnd is None:
        # empty: each search takes its default box around the gain in use
        # (design.search.area_ascent.default_bounds, design.search.abscissa.default_bounds)
        return entries, ()
    if not isinstance(bnd, list) or len(bnd) != len(ent):
        raise InputError("design.search.bounds", bnd, "must give one [min, max] per entry")
    out = []
    for i, b in enumerate(bnd):
        if not isinstance(b, list) or len(b) != 2:
            raise InputError(f"design.search.bounds[{i}]", b, "must be [min, max]")
        lo = _num(b[0], f"design.search.bounds[{i}]")
        hi = _num(b[1], f"design.search.bounds[{i}]")
        if lo > hi:
            raise InputError(f"design.search.bounds[{i}]", b, "min is above max")
        out.append((lo, hi))
    return entries, tuple(out)


def _points(problem, pts):
    """Named or explicit delay points inside the analysis box."""
    if pts is None:
        return ()
    if not isinstance(pts, list) or not pts:
        raise InputError(
            "design.search.points",
            pts,
            "must list point names of [analysis.points] or [tau1, tau2] pairs",
        )
    lo, hi = problem.box
    out = []
    for q, v in enumerate(pts):
        f = f"design.search.points[{q}]"
        if isinstance(v, str):
            if v not in problem.points:
                raise InputError(
                    f, v, "unknown point; known: " + (", ".join(sorted(problem.points)) or "none")
                )
            name, tau = v, tuple(problem.points[v])
        elif isinstance(v, list) and len(v) == len(lo):
            name, tau = f"p{q}", tuple(_num(x, f, nonneg=True) for x in v)
        else:
            raise InputError(f, v, f"must be a point name or {len(lo)} delays")
        if any(t < a - 1e-12 or t > b + 1e-12 for t, a, b in zip(tau, lo, hi)):
            raise InputError(f, v, f"lies outside the analysis box {problem.box_list}")
        out.append((name, tau))
    return tuple(out)
