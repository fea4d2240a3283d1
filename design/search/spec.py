"""The ``[design]`` table of a problem file, validated into a :class:`DesignSpec`.

The spec holds what every search shares (the choice rule, the nominal design, objective
weights, constraints, the schedule's margin, the twin) and the search strategy itself, one
class per kind (:mod:`design.search.base`), each checking its own keys. Each search takes only
its own keys of ``[design.search]``; a key of another kind is refused naming it.

Every key, with an example value::

    [design]
    choose = "objective"              # objective | re_sdom | area: rule for the best candidate
    [design.nominal]                  # given | lqr | place | lmi (see design.nominal.gains)
    method = "given"
    [design.search]
    kind = "alpha"                    # alpha | structured (area) | abscissa | joint | front |
                                      #   given (none): design.search.base.SEARCHES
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
                                      #   gradient (area ascent alone)
    starts = 8                        # structured (gradient), abscissa, joint: multistart size
    global_budget = 16                # structured, two_stage: grades of the evolution stage
                                      #   (default half the budget; the rest for the ascents)
    ascents = 2                       # structured, two_stage: feasible ascents from the best
                                      #   distinct gains of the evolution stage
    points = ["P5"]                   # abscissa: delay points (names of analysis.points
                                      # or [tau1, tau2]); default the inherent delays
    point = "P5"                      # front: its one delay point (default the inherent delays)
    radii = [0.1, 0.2, 0.4]           # front: trust-ball radii in box half-widths
    state = "x"                       # front: the state whose RMS tracking error is traded
    spread = 2.0                      # structured searches' default bounds
                                      #   k0 +- spread max(|k0|, sqrt(r_i c_j)); entries
                                      #   default to the nonzero entries of K
    track = 4                         # roots tracked per point by the epigraph NLP at first
    alternations = 4                  # joint: re-tune / reschedule rounds at most
    [design.objective]                # weights of the maximised score
    area = 1.0                        # stable-pocket area in the box (s^2)
    pockets = 0.0                     # per pocket
    schedulable = 0.0                 # bonus when the inherent delays can be scheduled
    [design.constraints]
    tracking_rms = { x = 0.011, theta = 0.02 }   # per state name, state units, on the twin at
                                      #   the operating point (design.grading.performance;
                                      #   tracking_rms_x, tracking_rms_theta: former aliases);
                                      #   imposed in the abscissa and joint searches from the
                                      #   frequency response (design.grading.tracking)
    tracking_peak = { x = 0.03 }
    max_re_sdom = -0.05               # 1/s, ceiling on Re s_dom at the operating point
    settling_time = 3.0               # s after an impulse disturbance
    hinf = 10.0                       # H-infinity norm, plant inputs -> states, or to
    hinf_output = { states = ["x"] }  #   z = C x + D w: { C = ..., D = ..., inputs = [...] }
    [design.robust]                   # abscissa, joint: the worst case over models x delays
    readings = ["printed", "hub_constant"]   # "printed", names of [readings], or "all"
    params = { c = [0.0011, 0.0088] } # a box of named plant parameters (vertices, centre)
    jitter_samples = 2                # the delay box: +-2 samples around each point, or
                                      #   jitter_box = [[-0.004, 0.004], [-0.004, 0.004]] (s)
    midpoints = false                 # the box's edge midpoints as members too
    grid = 5                          # certified roots on a 5 x 5 grid of each box (a check)
                                      #   (design.search.robust)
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

from dataclasses import dataclass, field, replace

from ctcr.errors import InputError
from ctcr.system import check_number as _num
from problems.performance import parse_hinf_output, parse_state_table, tracking_aliases
from problems.schema import DESIGN_KEYS

from design.search.base import Search, fields_of, search_class, whole
from design.search.given import Given
from design.search.robust import ROBUST_SEARCHES, Robust, parse_robust
from design.twin.linear import default_duration

__all__ = ["CHOICE_RULES", "DesignSpec", "parse_design", "with_search_settings"]

_KEYS = DESIGN_KEYS  # one schema for the problem file: problems.schema

#: How the best candidate is chosen: the weighted objective, the stable area alone, or the
#: rightmost root at the operating point.
CHOICE_RULES = ("objective", "re_sdom", "area")


def _default_weights() -> dict:
    return {"area": 1.0, "pockets": 0.0, "schedulable": 0.0}


@dataclass(frozen=True)
class DesignSpec:
    """A validated design: the search strategy and what every search shares.

    Built from a problem file by :func:`parse_design`, or directly (``DesignSpec(search=
    Abscissa(entries=...))``); building or ``dataclasses.replace`` re-checks every field.
    """

    search: Search = field(default_factory=Given)
    choose: str = "objective"
    nominal: dict = field(default_factory=lambda: {"method": "given"})
    weights: dict = field(default_factory=_default_weights)
    constraints: dict = field(default_factory=dict)
    margin_samples: int = 2
    twin_duration: float = 6.0
    delay_weight: float | None = None
    #: the model and delay sets of a robust design (:func:`design.search.robust.parse_robust`)
    robust: Robust | None = None

    def __post_init__(self):
        if not isinstance(self.search, Search):
            raise InputError("design.search", self.search, "must be a search strategy object")
        if self.choose not in CHOICE_RULES:
            raise InputError("design.choose", self.choose, "must be " + ", ".join(CHOICE_RULES))
        if not isinstance(self.nominal, dict):
            raise InputError("design.nominal", self.nominal, "must be a table")
        if not isinstance(self.weights, dict):
            raise InputError("design.objective", self.weights, "must be a table")
        w = _default_weights() | {
            k: _num(v, f"design.objective.{k}") for k, v in self.weights.items()
        }
        object.__setattr__(self, "weights", w)
        if not isinstance(self.constraints, dict):
            raise InputError("design.constraints", self.constraints, "must be a table")
        object.__setattr__(
            self,
            "margin_samples",
            whole(self.margin_samples, "design.schedule.margin_samples"),
        )
        object.__setattr__(
            self, "twin_duration", _num(self.twin_duration, "design.twin.duration", positive=True)
        )
        if self.delay_weight is not None:
            object.__setattr__(
                self,
                "delay_weight",
                _num(self.delay_weight, "design.schedule.delay_weight", nonneg=True),
            )
        if self.robust is not None:
            if not isinstance(self.robust, Robust):
                raise InputError(
                    "design.robust", self.robust, "must be a Robust (design.search.robust)"
                )
            if self.kind not in ROBUST_SEARCHES:
                raise InputError(
                    "design.robust",
                    [m.name for m in self.robust.models],
                    f"the {self.kind} search does not minimise a worst case; use "
                    + " or ".join(ROBUST_SEARCHES),
                )

    @property
    def kind(self) -> str:
        """The search's kind."""
        return self.search.kind

    @property
    def entries(self) -> tuple:
        """The search's free entries of K (() for a search over alpha or none)."""
        return getattr(self.search, "entries", ())

    def grading_settings(self) -> dict:
        """What a candidate's grade depends on besides the gain (part of its cache key)."""
        return {
            "weights": self.weights,
            "constraints": self.constraints,
            "margin_samples": self.margin_samples,
            "twin_duration": self.twin_duration,
            "delay_weight": self.delay_weight,
        }

    def to_dict(self) -> dict:
        """The settings as plain data (what a design result records)."""
        return {
            "choose": self.choose,
            "kind": self.kind,
            "weights": self.weights,
            "constraints": self.constraints,
            "margin_samples": self.margin_samples,
            "twin_duration": self.twin_duration,
            "delay_weight": self.delay_weight,
            "search": self.search.to_dict(),
            **({"robust": self.robust.to_dict()} if self.robust is not None else {}),
        }


def with_search_settings(spec: DesignSpec, **values) -> DesignSpec:
    """``spec`` with those of the search's settings in ``values`` that its kind has replaced
    (the others ignored): a cheaper variant of any search, e.g. for a quick report."""
    have = {k: v for k, v in values.items() if k in fields_of(type(spec.search))}
    return replace(spec, search=replace(spec.search, **have)) if have else spec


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
    s = dict(_table(d, "search"))
    search = search_class(s.get("kind", "none")).from_table(s, problem)
    c = tracking_aliases(_table(d, "constraints"), problem.state_names)  # former keys as tables
    cons = {}
    for k, v in c.items():
        if k in ("tracking_rms", "tracking_peak"):  # per state name, see problems.performance
            cons[k] = parse_state_table(v, problem.state_names, f"design.constraints.{k}")
        elif k == "hinf_output":  # z = C x + D w from named inputs, see problems.performance
            cons[k] = parse_hinf_output(v, problem.state_names, problem.input_names)
        else:
            cons[k] = _num(v, f"design.constraints.{k}", positive=(k != "max_re_sdom"))
    sc = _table(d, "schedule")
    tw = _table(d, "twin")
    spec = DesignSpec(
        search=search,
        choose=d.get("choose", "objective"),
        nominal=_table(d, "nominal") or {"method": "given"},
        weights=dict(_table(d, "objective")),
        constraints=cons,
        margin_samples=sc.get("margin_samples", 2),
        twin_duration=tw.get("duration", _default_twin_duration(problem)),
        delay_weight=sc.get("delay_weight"),
        robust=parse_robust(d["robust"], problem) if "robust" in d else None,
    )
    spec.search.check(problem, spec)
    return spec


def _default_twin_duration(problem) -> float:
    """Seconds of twin per candidate when ``design.twin.duration`` is silent: the paper's 6 s on
    the cart-pendulum's twin; on the linear twin the length of the run ``simulate`` makes (the
    problem's ``simulation.duration``), so that a tracking bound set from ``simulate`` is checked
    over the same window (6 s of a 40 s run with a 5 s transient would score 1 s of a 20 s-period
    reference)."""
    if problem.model == "cart_pendulum" or getattr(problem, "form", None) != "feedback":
        return 6.0
    return default_duration(problem)
