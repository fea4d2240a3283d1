"""Independent checks of a designed gain at its operating point, and JSON-safe plain data.

Every gain the design modes return is re-checked by routes that share nothing with the search
that produced it: the exact CTCR map of the gain (Olgac & Sipahi 2002; Fazelinia, Sipahi &
Olgac 2007) must put the operating point strictly inside a stable pocket, with the whole-sample
margin the schedule promises; the certified rightmost roots (argument-principle count, Michiels &
Niculescu 2014, section 1.1) must agree with the map's unstable-root count (zero); and, where the
plant's twin has a reference to track, the twin is run at the point and its tracking error per
state compared with the bounds (``tracking_rms``, ``tracking_peak``).
"""

from __future__ import annotations

import math

import numpy as np

from ctcr.stability_map import stability_map
from problems.performance import TRACKING_KEYS

from design.grading.performance import performance_violations, tracking_run
from design.twin import tracked_states

__all__ = ["bound_activity", "json_safe", "verify_gain"]


def json_safe(obj, path: str = "", nulls: list | None = None):
    """``obj`` as plain JSON data; a non-finite float becomes None and its path is noted."""
    if nulls is None:
        nulls = []
    if isinstance(obj, dict):
        return {
            str(k): json_safe(v, f"{path}.{k}" if path else str(k), nulls) for k, v in obj.items()
        }
    if isinstance(obj, (list, tuple)):
        return [json_safe(v, f"{path}[{i}]", nulls) for i, v in enumerate(obj)]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist(), path, nulls)
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        x = float(obj)
        if not math.isfinite(x):
            nulls.append({"path": path, "reason": f"not a finite number ({x})"})
            return None
        return x
    if isinstance(obj, complex):
        return [json_safe(obj.real, path, nulls), json_safe(obj.imag, path, nulls)]
    return obj


def bound_activity(k, lo, hi, entries, rel: float = 1e-6) -> list:
    """Free entries sitting on a bound: within ``rel`` of the box width (IPOPT's bound
    constraints are met to its tolerance 1e-10 times a scale, far inside 1e-6)."""
    out = []
    for e, v, a, b in zip(entries, k, lo, hi):
        tol = rel * max(b - a, 1e-12)
        if v <= a + tol:
            out.append(
                {
                    "entry": list(e),
                    "side": "lower",
                    "bound": float(a),
                    "value": float(v),
                }
            )
        elif v >= b - tol:
            out.append(
                {
                    "entry": list(e),
                    "side": "upper",
                    "bound": float(b),
                    "value": float(v),
                }
            )
    return out


def verify_gain(
    problem,
    K,
    tau,
    roots,
    *,
    margin_samples: int = 0,
    twin_duration=None,
    constraints=None,
    smap=None,
) -> dict:
    """Re-check gain ``K`` at delay point ``tau`` (see the module docstring).

    ``roots`` is the certified :class:`ctcr.roots.RootsResult` at ``tau``. ``smap`` an already
    computed CTCR map of the gain (else it is computed). Returns plain data: ``ok`` is True when
    the roots are certified, the map says stable with the margin and both agree.
    """
    from design.scheduling.regions import regions_of

    cand = problem.with_gain(K, 1.0)
    m = smap if smap is not None else stability_map(cand.system, problem.box_list)
    tau = np.asarray(tau, float)
    v = m.query(tau)
    R = regions_of(m)
    Ts = problem.sample_period or 0.0
    pocket = int(R.pocket_of(tau[None, :], 0.0)[0])
    half = margin_samples * Ts
    margin_ok = bool(R.pocket_of(tau[None, :], half)[0] >= 0) if pocket >= 0 else False
    unstable = roots.unstable_count()
    out = {
        "tau": tau.tolist(),
        "roots": {
            "certified": bool(roots.certified),
            "status": roots.status,
            "re_sdom": float(roots.dominant.real),
            "s_dom": complex(roots.dominant),
            "N": int(roots.N),
            "cut": float(roots.cut),
            "unstable": int(unstable),
        },
        "ctcr": {
            "verdict": v.verdict,
            "unstable_roots": int(v.unstable_roots),
            "pocket": pocket if pocket >= 0 else None,
            "pocket_area": float(m.pockets[pocket].area) if pocket >= 0 else None,
            "pockets": len(m.pockets),
            "stable_area": float(m.stable_area),
            "boundary_distance": R.boundary_distance(tau),
            "margin_samples": int(margin_samples),
            "margin_ok": margin_ok,
        },
        "agree": bool(v.verdict != "boundary" and v.unstable_roots == unstable),
        "twin": None,
    }
    ok = roots.certified and out["agree"] and v.verdict == "stable" and margin_ok
    if v.verdict == "stable" and tracked_states(cand):
        tw = tracking_run(cand, tuple(tau), twin_duration)
        cons = constraints or {}
        tw["violations"] = performance_violations(
            {"tracking": tw}, {k: cons[k] for k in TRACKING_KEYS if k in cons}
        )
        out["twin"] = tw
    out["ok"] = bool(ok)
    return out
