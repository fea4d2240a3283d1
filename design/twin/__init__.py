"""Simulation of designs on twins: one entry, :func:`simulate`, and one result,
:class:`Simulation`, for the sampled-data linear twin of any feedback-form plant
(:mod:`.linear`) and the cart-pendulum's nonlinear sampled-data twin (the seed paper's rig,
section V; :mod:`.cart_pendulum`) with its reference and disturbance scenarios. (The
continuous-time simulation of the linear delay equation that cross-checks the twins is a
reference solver of the tests.)"""

from design.twin.delays import DelayRealisation, realise_delays
from design.twin.entry import TwinDefaults, simulate, tracked_states, twin_of, twin_settings
from design.twin.linear_settings import LinearTwinSettings
from design.twin.metrics import ImpulseMetrics, RunStatus, StateTracking
from design.twin.scenarios import SCENARIOS, make_scenario
from design.twin.settings import TwinSettings, settings_from_problem
from design.twin.simulation import TWIN_LABELS, Simulation

__all__ = [
    "simulate",
    "Simulation",
    "TWIN_LABELS",
    "twin_of",
    "twin_settings",
    "tracked_states",
    "TwinDefaults",
    "RunStatus",
    "StateTracking",
    "ImpulseMetrics",
    "settings_from_problem",
    "TwinSettings",
    "LinearTwinSettings",
    "DelayRealisation",
    "realise_delays",
    "SCENARIOS",
    "make_scenario",
]
