"""ctcr: exact stability analysis of LTI multiple-time-delay systems.

    x'(t) = A0 x(t) + sum_k A_k x(t - tau_k)

- :class:`DelaySystem` — the system, from raw matrices or a feedback form (``from_feedback``).
- :func:`stability_map` — the exact CTCR map over a box of one or two delays: crossing curves,
  root tendencies, unstable-root counts in every region, stable pockets as polygons.
- :class:`DelayMap` — what both maps offer (``query(tau)`` -> :class:`PointVerdict`, the count
  at the origin, ``zero_root``, ``remarks``, the stable measure and its unit, ``to_dict()``).
- :func:`rightmost_roots` — certified rightmost characteristic roots at any delay point.
- :func:`point_stability` — stable / unstable / boundary at delay points (any number of delays).
- :func:`dominant_map` — Re s_dom over a grid of the delay plane.
- :func:`root_sensitivity`, :func:`abscissa_gradient`, :func:`area_gradient` — derivatives of
  roots, of the spectral abscissa (active set) and of the stable area with respect to parameters.
- :class:`SampledLoop`, :func:`sampled_roots` — the sampled-data loop that runs (zero-order hold,
  whole-sample delay buffers) as an exact discrete-time system: its certified spectral radius
  and decay rate, and the rate's gradient in the gains.
- :func:`delay_margin` — the half-width of the largest stable box about a delay point, exact
  from the crossing curves, with its gradient.

The package depends on numpy, scipy and shapely only, and knows nothing of the applications
built on it.
"""

from .area_gradient import AreaGradient, area_gradient
from .dominant import dominant_map
from .errors import ConsistencyError, InputError
from .margin import DelayMargin, delay_margin
from .point import point_stability
from .protocol import DelayMap, PointVerdict, Verdict
from .roots import RootsResult, RootsStatus, rightmost_roots
from .sampled import SampledLoop, SampledRoots, sampled_roots
from .sensitivity import (
    AbscissaGradient,
    RootSensitivity,
    abscissa_gradient,
    gain_derivatives,
    root_sensitivities,
    root_sensitivity,
)
from .stability_map import stability_map
from .system import DelaySystem

__all__ = [
    "DelaySystem",
    "stability_map",
    "rightmost_roots",
    "point_stability",
    "dominant_map",
    "InputError",
    "ConsistencyError",
    "DelayMap",
    "PointVerdict",
    "Verdict",
    "RootsResult",
    "RootsStatus",
]
__all__ += [
    "AbscissaGradient",
    "DelayMargin",
    "delay_margin",
    "AreaGradient",
    "RootSensitivity",
    "abscissa_gradient",
    "area_gradient",
    "gain_derivatives",
    "root_sensitivities",
    "root_sensitivity",
]
__all__ += ["SampledLoop", "SampledRoots", "sampled_roots"]
