"""Simulation of designs: the sampled-data linear twin of any feedback-form plant
(:mod:`.linear`), the cart-pendulum's nonlinear sampled-data twin (the seed paper's rig,
section V), its reference and disturbance scenarios, and a continuous-time simulation of the
linear delay equation used to cross-check the twins."""

from design.twin.cart_pendulum import TwinResult, simulate
from design.twin.delays import DelayRealisation, realise_delays
from design.twin.linear import LinearTwinResult, simulate_linear
from design.twin.linear_settings import LinearTwinSettings
from design.twin.settings import TwinSettings, settings_from_problem
from design.twin.scenarios import SCENARIOS, make_scenario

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
