"""The ``[readings]`` table of a problem file: named alternative readings of the paper.

A reading changes some physical parameters of a model-based plant, or the delay lines, and says
why it is defensible (``why = "..."``); :meth:`problems.problem.Problem.with_reading` applies one.
Every key is checked here, at load; the field named in an error is ``readings.NAME.KEY``.
"""

from __future__ import annotations

from dataclasses import replace

from ctcr.errors import InputError
from ctcr.system import DelaySystem
from ctcr.system import check_number as _number

from .cart_pendulum import CartPendulumParameters

__all__ = ["parse_readings"]


def parse_readings(doc: dict, params, lines, kind, system_names, pA, pB, K) -> dict:
    """The ``[readings]`` table, every key checked (the field named is readings.NAME.KEY)."""
    table = doc.get("readings", {})
    if not isinstance(table, dict):
        raise InputError("readings", table, "must be a table of name = { changes, why = text }")
    if table and params is None:
        raise InputError(
            "readings",
            sorted(table),
            "readings change the parameters of a "
            "model-based plant ([plant] model = ...); this plant has none",
        )
    known = set(CartPendulumParameters.__dataclass_fields__)
    out = {}
    for name, r in table.items():
        w = f"readings.{name}"
        if not isinstance(r, dict):
            raise InputError(w, r, "must be a table { PARAMETER = value, ..., why = text }")
        why = r.get("why")
        if not isinstance(why, str) or not why.strip():
            raise InputError(
                f"{w}.why", why, "is required: a sentence saying why this reading is defensible"
            )
        changes = {}
        for k, v in r.items():
            if k == "why":
                continue
            if k == "lines":
                if not isinstance(v, list) or not v or not all(isinstance(g, list) for g in v):
                    raise InputError(
                        f"{w}.lines",
                        v,
                        "must be a list of line-index lists, one per delay (as delays.lines)",
                    )
                try:
                    DelaySystem.from_feedback(pA, pB, K, v, kind, names=system_names)
                except InputError as exc:
                    raise InputError(f"{w}.lines", v, exc.reason) from None
                changes[k] = [[int(i) for i in g] for g in v]
                continue
            if k not in known:
                raise InputError(
                    f"{w}.{k}",
                    v,
                    "unknown key; a reading changes plant "
                    f"parameters ({', '.join(sorted(known))}) or lines, and "
                    "says why",
                )
            changes[k] = _number(v, f"{w}.{k}")
        if not changes:
            raise InputError(w, r, "changes nothing: give at least one parameter or lines")
        pars = {k: v for k, v in changes.items() if k != "lines"}
        try:
            replace(params, **pars)  # the model's own checks (positive masses, ...)
        except InputError as exc:
            raise InputError(f"{w}.{exc.field.rsplit('.', 1)[-1]}", exc.value, exc.reason) from None
        out[str(name)] = {"changes": changes, "why": why.strip()}
    return out
