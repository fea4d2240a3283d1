"""Numbers and text as the report shows them; formatting only, no arithmetic.

These are the template's filters (``num``, ``tau``, ``paragraphs``, ``verdict``) and its
``cplx`` function. A value that is missing (Jinja's ``Undefined``) or null is shown as an em dash.
"""

from __future__ import annotations

import math

import jinja2
from markupsafe import Markup

__all__ = [
    "fmt_complex",
    "fmt_num",
    "fmt_tau",
    "given",
    "paragraphs",
    "tau_text",
    "verdict_word",
]


def given(x) -> bool:
    """Present in the result: neither missing (Jinja's Undefined) nor null."""
    return not isinstance(x, jinja2.Undefined) and x is not None


def fmt_num(x, digits: int = 4) -> str:
    """A number as text with ``digits`` significant digits; None or missing as an em dash."""
    if not given(x):
        return "\u2014"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        if math.isnan(x):
            return "NaN"
        if math.isinf(x):
            return "inf" if x > 0 else "-inf"
        return f"{x:.{digits}g}"
    return str(x)


def fmt_tau(v, digits: int = 4) -> str:
    """A delay point ``(tau1, tau2, ...)`` with :func:`fmt_num` entries; one delay as its value
    alone (``0.002``, not ``(0.002)``)."""
    if not given(v):
        return "\u2014"
    if isinstance(v, (int, float)):
        return fmt_num(v, digits)
    v = list(v)
    if len(v) == 1:
        return fmt_num(v[0], digits)
    return "(" + ", ".join(fmt_num(t, digits) for t in v) + ")"


def tau_text(v, unit: str = "", digits: int = 4) -> str:
    """A delay point (or a list of sample counts) as running text: ``(0.01, 0.8) s``, one delay
    as ``0.002 s``; the same digits as the report's tables (:func:`fmt_tau`)."""
    t = fmt_tau(v, digits)
    return f"{t} {unit}" if unit else t


def fmt_complex(re, im, digits: int = 4) -> str:
    """``re + im i`` (the sign of a negative zero imaginary part kept)."""
    if not given(re):
        return "\u2014"
    if not given(im):
        return fmt_num(re, digits)
    sign = "-" if (im < 0 or (im == 0 and math.copysign(1.0, im) < 0)) else "+"
    return f"{fmt_num(re, digits)} {sign} {fmt_num(abs(im), digits)}i"


def paragraphs(text) -> Markup:
    """Escaped text, blank-line separated paragraphs as <p> elements."""
    if not given(text) or not text:
        return Markup("")
    parts = [p.strip() for p in str(text).split("\n\n") if p.strip()]
    return Markup("\n").join(Markup("<p>{}</p>").format(" ".join(p.split())) for p in parts)


def verdict_word(agree) -> str:
    """``true`` / ``false`` / ``null`` of a reproduction row as agree / disagree / not checked."""
    return {True: "agree", False: "disagree", None: "not checked"}[agree]
