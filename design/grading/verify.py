"""Plain data of results and the bound activity of designed gains.

A designed gain is re-checked by being graded like every candidate
(:func:`design.grading.grader.grade` at its operating point: the exact CTCR map where one exists,
the verdict and whole-sample margin there, the certified rightmost roots, which must agree with
the map's count, and the twin); what is here are the two small helpers of its plain data.
"""

from __future__ import annotations

import math

import numpy as np


__all__ = ["bound_activity", "json_safe"]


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
