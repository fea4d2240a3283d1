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
x and one for theta. A tracking bound on a state needs a reference on that state. Everything
here is checked by name only (no numerics beyond finiteness): an :class:`InputError` names the
dotted key, e.g. ``simulation.reference.angle`` or ``design.constraints.tracking_rms.angle``.
"""

from __future__ import annotations

from ctcr.errors import InputError
from ctcr.system import check_number as _number

__all__ = [
    "CART_PENDULUM_KEYS",
    "TRACKING_KEYS",
    "check_performance",
    "parse_reference",
    "parse_state_table",
]

#: Generic tracking bounds, tables keyed by state name.
TRACKING_KEYS = ("tracking_rms", "tracking_peak")
#: The cart-pendulum's own keys (its nonlinear twin reports x and theta only).
CART_PENDULUM_KEYS = ("tracking_rms_x", "tracking_rms_theta")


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
    cons = (design or {}).get("constraints", {})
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
