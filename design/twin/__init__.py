"""Simulation of designs: the sampled-data linear twin of any feedback-form plant
(:mod:`.linear`), the cart-pendulum's nonlinear sampled-data twin (the seed paper's rig,
section V), its reference and disturbance scenarios, and a continuous-time simulation of the
linear delay equation used to cross-check the twins."""

from .cart_pendulum import TwinResult, simulate
from .delays import DelayRealisation, realise_delays
from .linear import LinearTwinResult, simulate_linear
from .linear_settings import LinearTwinSettings
from .settings import TwinSettings, settings_from_problem
from .scenarios import SCENARIOS, make_scenario

__all__ = [
    "simulate",
    "settings_from_problem",
    "TwinSettings",
    "TwinResult",
    "DelayRealisation",
    "realise_delays",
    "simulate_linear",
    "LinearTwinResult",
    "LinearTwinSettings",
    "SCENARIOS",
    "make_scenario",
]
