"""The one entry to the twins: :func:`simulate` runs the plant's twin and returns a
:class:`design.twin.simulation.Simulation`.

The cart-pendulum (``plant.model = "cart_pendulum"``) runs on its nonlinear sampled-data twin
(:mod:`design.twin.cart_pendulum`, the seed paper's rig of section V); every other
feedback-form plant on the sampled-data linear twin (:mod:`design.twin.linear`). This module
is the only place outside the two twins that knows which plant runs on which twin.
"""

from __future__ import annotations

from typing import NamedTuple

from ctcr.errors import InputError

from design.twin.linear import simulate_linear
from design.twin.linear_settings import linear_settings_from_problem
from design.twin.settings import settings_from_problem
from design.twin.simulation import Simulation

__all__ = ["TwinDefaults", "simulate", "tracked_states", "twin_of", "twin_settings"]


def twin_of(problem) -> str:
    """``"cart_pendulum"`` for the seed paper's plant model, ``"linear"`` for any other."""
    return "cart_pendulum" if getattr(problem, "model", None) == "cart_pendulum" else "linear"


def _check_feedback(problem):
    if getattr(problem, "form", None) != "feedback":
        raise InputError(
            "problem",
            getattr(problem, "title", problem),
            "a twin needs a feedback-form problem (plant, controller K and delay lines), "
            "not a raw delay system",
        )


class TwinDefaults(NamedTuple):
    """What a problem's ``[simulation]`` table sets for its twin.

    ``settings`` is a :class:`design.twin.settings.TwinSettings` (cart-pendulum) or a
    :class:`design.twin.linear_settings.LinearTwinSettings` (any other plant); ``duration``
    the file's ``simulation.duration`` (s) or None; ``impulse`` its ``simulation.impulse``
    table as written (checked) or None.
    """

    settings: object
    duration: float | None
    impulse: dict | None


def twin_settings(problem) -> TwinDefaults:
    """The settings, duration and impulse the problem file gives its twin (checked; an
    :class:`InputError` names ``simulation.KEY``)."""
    _check_feedback(problem)
    raw_impulse = (getattr(problem, "simulation", None) or {}).get("impulse")
    if twin_of(problem) == "cart_pendulum":
        settings, duration, _ = settings_from_problem(problem)
    else:
        settings, duration, _, _ = linear_settings_from_problem(problem)
    return TwinDefaults(settings, duration, None if raw_impulse is None else dict(raw_impulse))


def tracked_states(problem) -> tuple:
    """The states the twin's tracking scenario has a reference for: x and theta on the
    cart-pendulum (eq. (14)), the states of ``simulation.reference`` on any other plant
    (empty: the linear twin regulates to the origin)."""
    _check_feedback(problem)
    if twin_of(problem) == "cart_pendulum":
        from design.twin.cart_pendulum import TRACKED  # lazy: the nonlinear twin, see simulate

        return TRACKED
    return linear_settings_from_problem(problem)[3].names


def simulate(
    problem,
    K=None,
    *,
    at=None,
    scenario: str = "tracking",
    duration: float | None = None,
    settings=None,
    impulse=None,
    reference=None,
    initial=None,
    tau_field: str = "at",
) -> Simulation:
    """Run the plant's twin with gain ``K`` at the delay point ``at``.

    Parameters
    ----------
    problem : problems.problem.Problem
        A feedback-form problem (plant, gain, delay lines); its ``[simulation]`` table supplies
        the defaults of the run.
    K : array (p x n), optional
        The gain to simulate; default the problem's own gain in use (alpha K0).
    at : sequence of float, optional
        Total delay of each feedback line (s), at least the line's inherent delay; rounded to
        whole samples (``result.delays`` reports the rounding). Default the inherent delays
        (the rig as it is, no hold buffer; zero where the problem gives none).
    scenario : {"tracking", "impulse"}
        Tracking of the references (eq. (14) on the cart-pendulum, ``simulation.reference``
        on other plants), or the same with an impulse on an input that the controller does not
        know about.
    duration : float, optional
        Simulated time (s); default ``simulation.duration`` or 10 s.
    settings : TwinSettings or LinearTwinSettings, optional
        Replace the problem's ``[simulation]`` settings (the type of the plant's twin, see
        :func:`twin_settings`).
    impulse : dict or Impulse or InputImpulse, optional
        The pulse of the impulse scenario: ``amplitude``, ``width`` (s), ``time`` (s) and, on
        the linear twin, ``input`` (default ``simulation.impulse``).
    reference : Reference or SineReference, optional
        Other references than the problem's.
    initial : array of n, optional
        Initial plant state (default from the settings' ``start``).
    tau_field : str
        The field an error about ``at`` names (the command line passes ``--at``).

    Returns
    -------
    Simulation
        The same type from either twin: time series, status and verdict, metrics per state.

    Raises
    ------
    InputError
        A raw-form problem, a gain of the wrong shape, a delay below the inherent delay, a
        bad duration, scenario or setting (one line naming the field).
    """
    _check_feedback(problem)
    if K is not None:
        problem = problem.with_gain(K, 1.0)
    if at is None:
        at = problem.inherent if problem.inherent is not None else (0.0,) * problem.system.m
    opts = dict(
        settings=settings,
        impulse=impulse,
        reference=reference,
        initial=initial,
        tau_field=tau_field,
    )
    if twin_of(problem) == "cart_pendulum":
        # the nonlinear twin (about 10 ms to import) stays out of start-up until it runs
        from design.twin.cart_pendulum import simulate_cart_pendulum  # lazy: start-up

        return simulate_cart_pendulum(problem, at, scenario, duration, **opts)
    return simulate_linear(problem, at, scenario, duration, **opts)
