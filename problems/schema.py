"""The keys of every table of a problem file, in one place.

The loader (:func:`problems.load.parse_problem`) checks every key of every table when the file is
read, so a misspelt key anywhere (``[simulation] frictoin = false``, ``nominal = { QQ = 1 }``)
is refused at once with a one-line error naming the dotted key, before any work. The values are
checked where they are used (:mod:`design.search.spec`, :mod:`design.nominal.gains`, the
twins' settings), which take their key sets from here; the test suite checks that the twins'
key sets equal the fields of their settings classes, so the two cannot drift apart.
"""

from __future__ import annotations

from ctcr.errors import InputError

__all__ = [
    "SECTION_KEYS",
    "DESIGN_KEYS",
    "NOMINAL_KEYS",
    "SIMULATION_KEYS",
    "IMPULSE_KEYS",
    "check_section_keys",
    "check_design_keys",
    "check_simulation_keys",
]

#: The top level of a problem file and its plain tables (``[design]`` and ``[simulation]``
#: have their own key sets below).
SECTION_KEYS = {
    "": {
        "title",
        "description",
        "system",
        "plant",
        "controller",
        "delays",
        "analysis",
        "design",
        "simulation",
        "readings",
        "units",  # checked by problems.units.Units.parse
    },
    "system": {"A0", "A", "names"},
    "plant": {"model", "parameters", "A", "B", "state_names", "input_names"},
    "controller": {"K", "alpha"},
    "delays": {"kind", "lines", "names", "inherent", "sample_period"},
    "analysis": {"box", "points"},
}

#: ``[design]`` and its sub-tables.
DESIGN_KEYS = {
    "": frozenset(
        {"choose", "nominal", "search", "objective", "constraints", "schedule", "twin", "robust"}
    ),
    "search": frozenset(
        {
            "kind",
            "alpha_range",
            "alpha_grid",
            "refine",
            "entries",
            "bounds",
            "budget",
            "seed",
            "casadi",
            "method",
            "starts",
            "global_budget",
            "ascents",
            "points",
            "spread",
            "track",
            "alternations",
            "point",
            "radii",
            "state",
        }
    ),
    "objective": frozenset({"area", "pockets", "schedulable"}),
    "constraints": frozenset(
        {
            # read as tracking_rms.x and tracking_rms.theta (problems.performance.TRACKING_ALIASES)
            "tracking_rms_x",
            "tracking_rms_theta",
            "max_re_sdom",
            "tracking_rms",
            "tracking_peak",
            "settling_time",
            "hinf",
            "hinf_output",  # the bound's performance output (problems.performance)
        }
    ),
    "schedule": frozenset({"margin_samples", "delay_weight"}),
    "twin": frozenset({"duration"}),
    # the model and delay sets of a robust design (design.search.robust)
    "robust": frozenset(
        {"readings", "params", "jitter_samples", "jitter_box", "midpoints", "grid"}
    ),
}

#: ``[design.nominal]``: the keys each method takes.
NOMINAL_KEYS = {
    "given": frozenset({"method"}),
    "lqr": frozenset({"method", "Q", "R"}),
    "place": frozenset({"method", "poles"}),
    "lmi": frozenset({"method", "region", "max_gain"}),
}

#: ``[simulation]`` for the cart-pendulum's nonlinear twin and for the linear twin of any other
#: plant (the fields of :class:`design.twin.settings.TwinSettings` and
#: :class:`design.twin.linear_settings.LinearTwinSettings`, plus the run's own keys).
SIMULATION_KEYS = {
    "cart_pendulum": frozenset(
        {
            "friction",
            "quantisation",
            "x_resolution",
            "theta_counts",
            "differentiator_bandwidth",
            "friction_velocity_scale",
            "substeps",
            "transient",
            "settle_band",
            "fit_start",
            "fit_floor",
            "limit_x",
            "limit_theta",
            "start",
            "duration",
            "impulse",
        }
    ),
    "linear": frozenset(
        {
            "quantisation",
            "noise",
            "seed",
            "limits",
            "transient",
            "settle_band",
            "fit_start",
            "fit_floor",
            "start",
            "duration",
            "impulse",
            "reference",
        }
    ),
}

#: Keys of ``[simulation.impulse]`` for each twin.
IMPULSE_KEYS = {
    "cart_pendulum": frozenset({"amplitude", "width", "time"}),
    "linear": frozenset({"input", "amplitude", "width", "time"}),
}


def _unknown(table: dict, allowed, where: str):
    for key in table:
        if key not in allowed:
            raise InputError(
                f"{where}.{key}", table[key], f"unknown key; allowed: {', '.join(sorted(allowed))}"
            )


def check_section_keys(table: dict, section: str) -> None:
    """Every key of the top level (``section`` "") or of a plain table is known."""
    allowed = SECTION_KEYS[section]
    for key in table:
        if key not in allowed:
            where = f"{section}.{key}" if section else key
            raise InputError(
                where,
                table[key],
                f"unknown key in [{section or 'top level'}]; allowed: {', '.join(sorted(allowed))}",
            )


def check_design_keys(design: dict) -> None:
    """Every key of ``[design]`` and its sub-tables is known (values are checked on use)."""
    if not isinstance(design, dict):
        raise InputError("design", design, "must be a table")
    _unknown(design, DESIGN_KEYS[""], "design")
    for name, allowed in DESIGN_KEYS.items():
        if name and isinstance(design.get(name), dict):
            _unknown(design[name], allowed, f"design.{name}")
    nominal = design.get("nominal")
    if isinstance(nominal, dict):
        method = nominal.get("method", "given")
        if method not in NOMINAL_KEYS:
            raise InputError(
                "design.nominal.method", method, f"must be one of {', '.join(NOMINAL_KEYS)}"
            )
        for key in nominal:
            if key not in NOMINAL_KEYS[method]:
                raise InputError(
                    f"design.nominal.{key}",
                    nominal[key],
                    f"not a setting of method {method}; its settings: "
                    f"{', '.join(sorted(NOMINAL_KEYS[method]))}",
                )


def check_simulation_keys(simulation: dict, model: str | None) -> None:
    """Every key of ``[simulation]`` is one the plant's twin knows."""
    if not isinstance(simulation, dict):
        raise InputError("simulation", simulation, "must be a table")
    twin = "cart_pendulum" if model == "cart_pendulum" else "linear"
    _unknown(simulation, SIMULATION_KEYS[twin], "simulation")
    if isinstance(simulation.get("impulse"), dict):
        _unknown(simulation["impulse"], IMPULSE_KEYS[twin], "simulation.impulse")
