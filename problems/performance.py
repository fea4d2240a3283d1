"""Performance entries of a problem file that name states and inputs, checked when it loads.

    [simulation]
    reference = { angle = [0.5, 0.5] }         # state = [amplitude, frequency in Hz]: a sine
    impulse = { input = "torque", amplitude = 1.0, width = 0.01, time = 1.0 }
    quantisation = { angle = 1e-3 }             # per-state resolution (state units)
    noise = { angle = 1e-4 }                    # per-state standard deviation of sensor noise
    limits = { angle = 2.0 }                    # per-state divergence thresholds on the error

    [design.constraints]
    tracking_rms = { angle = 0.01 }             # RMS tracking error per state (state units)
    tracking_peak = { angle = 0.02 }            # peak tracking error per state
    settling_time = 3.0                         # s, after an impulse disturbance
    hinf = 10.0                                 # H-infinity norm, inputs -> states

A reference is a sine ``a sin(2 pi f t)`` per state, as the seed paper's eq. (14) gives one for
x and one for theta. A tracking bound on a state needs a reference on that state. The
cart-pendulum's former keys ``tracking_rms_x`` and ``tracking_rms_theta`` are read as
``tracking_rms.x`` and ``tracking_rms.theta`` (:func:`tracking_aliases`), here and where the
design spec is parsed, so that nothing past the loader knows them. Everything
here is checked by name only (no numerics beyond finiteness): an :class:`InputError` names the
dotted key, e.g. ``simulation.reference.angle`` or ``design.constraints.tracking_rms.angle``.
"""

from __future__ import annotations

from ctcr.errors import InputError
from ctcr.system import check_number as _number

__all__ = [
    "TRACKING_ALIASES",
    "TRACKING_KEYS",
    "check_performance",
    "parse_reference",
    "parse_state_table",
    "tracking_aliases",
]

#: Tracking bounds, tables keyed by state name.
TRACKING_KEYS = ("tracking_rms", "tracking_peak")
#: The cart-pendulum's former keys, read as entries of the per-state tables: key -> (table, state).
TRACKING_ALIASES = {
    "tracking_rms_x": ("tracking_rms", "x"),
    "tracking_rms_theta": ("tracking_rms", "theta"),
}


def tracking_aliases(constraints, state_names) -> dict:
    """``[design.constraints]`` with the former keys folded into the per-state tables.

    ``tracking_rms_x = 0.011`` reads as ``tracking_rms = { x = 0.011 }`` (the table takes the
    place of the first key that opens it, the other keys keep their order). An alias on a state
    the plant lacks, or one that repeats an entry of the table, is an :class:`InputError`
    naming ``design.constraints.<alias>``. Anything but a dict is returned as it is (the design
    spec reports the type error).
    """
    if not isinstance(constraints, dict) or not any(k in TRACKING_ALIASES for k in constraints):
        return constraints
    names = tuple(state_names)
    out: dict = {}
    for key, value in constraints.items():
        if key not in TRACKING_ALIASES:
            if key in TRACKING_KEYS and key in out:  # opened by an alias before it
                if not isinstance(value, dict):
                    raise InputError(
                        f"design.constraints.{key}", value, "must be a table of state = number"
                    )
                for name, v in value.items():
                    if name in out[key]:
                        _repeated(key, name, out[key][name])
                    out[key][name] = v
                continue
            out[key] = value
            continue
        table, name = TRACKING_ALIASES[key]
        field = f"design.constraints.{key}"
        if name not in names:
            raise InputError(
                field, value, f"reads as {table}.{name}; no state {name}: states {', '.join(names)}"
            )
        entries = out.setdefault(table, {})
        if not isinstance(entries, dict):
            raise InputError(
                f"design.constraints.{table}", entries, "must be a table of state = number"
            )
        entries = out[table] = dict(entries)
        if name in entries:
            _repeated(table, name, value, alias=key)
        entries[name] = value
    return out


def _repeated(table: str, name: str, value, alias: str | None = None):
    key = alias or next(k for k, v in TRACKING_ALIASES.items() if v == (table, name))
    raise InputError(
        f"design.constraints.{key}",
        value,
        f"bounds the same state as design.constraints.{table}.{name}; give one of the two",
    )


def _state(name, names: tuple, field: str) -> int:
    if name not in names:
        raise InputError(field, name, f"no state of that name; states: {', '.join(names)}")
    return names.index(name)


def parse_reference(raw, state_names, field: str = "simulation.reference") -> dict:
    """``{state name: (amplitude, frequency in Hz)}`` from ``{name = [a, f], ...}``.

    The frequency must be positive (a sine of frequency 0 is identically zero); the amplitude
    may have either sign.
    """
    out = {}
    for key, name, v in _state_entries(raw, state_names, field, "[amplitude, frequency_hz]"):
        if not isinstance(v, (list, tuple)) or len(v) != 2:
            raise InputError(key, v, "must be [amplitude, frequency_hz]")
        out[name] = (_number(v[0], key), _number(v[1], key, positive=True))
    return out


def parse_state_table(raw, state_names, field: str, *, positive: bool = True) -> dict:
    """``{state name: number}`` from a table keyed by state names (positive numbers)."""
    return {
        name: _number(v, key, positive=positive, nonneg=not positive)
        for key, name, v in _state_entries(raw, state_names, field, "number")
    }


def _state_entries(raw, state_names, field: str, what: str):
    """(field.name, name, value) of a table keyed by state names, each name checked."""
    names = tuple(state_names)
    if not isinstance(raw, dict):
        raise InputError(field, raw, f"must be a table of state = {what}")
    for name, v in raw.items():
        key = f"{field}.{name}"
        _state(name, names, key)
        yield key, name, v


def check_performance(
    simulation: dict, design: dict, state_names, input_names, model: str | None = None
) -> None:
    """Check the name-bearing entries of ``[simulation]`` and ``[design.constraints]``.

    Raises :class:`InputError` naming the dotted key for a reference, a quantisation, a noise
    or a limit on a state that does not exist, an impulse on an input that does not exist, and
    a tracking bound on a state that has no reference (for the cart-pendulum, whose twin
    follows eq. (14) unless told otherwise, x and theta always have one).
    """
    names = tuple(state_names)
    sim = simulation or {}
    refs = {}
    if "reference" in sim:
        refs = parse_reference(sim["reference"], names)
    for key in ("quantisation", "noise", "limits"):
        if isinstance(sim.get(key), dict):
            parse_state_table(sim[key], names, f"simulation.{key}")
    imp = sim.get("impulse")
    if isinstance(imp, dict) and "input" in imp and imp["input"] not in tuple(input_names):
        raise InputError(
            "simulation.impulse.input",
            imp["input"],
            f"no input of that name; inputs: {', '.join(input_names)}",
        )
    cons = tracking_aliases((design or {}).get("constraints", {}), names)
    if not isinstance(cons, dict):
        return  # the design spec reports the type error
    referenced = set(refs)
    if model == "cart_pendulum" and "reference" not in sim:
        referenced = {"x", "theta"}  # eq. (14)
    for key in TRACKING_KEYS:
        if key not in cons:
            continue
        field = f"design.constraints.{key}"
        bounds = parse_state_table(cons[key], names, field)
        for name in bounds:
            if name not in referenced:
                raise InputError(
                    f"{field}.{name}",
                    bounds[name],
                    f"a tracking bound needs a reference: add "
                    f"simulation.reference.{name} = [amplitude, frequency_hz]",
                )
