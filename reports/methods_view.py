"""The methods section, written from the problem the report is of.

:func:`methods_view` gives the section's paragraphs and its numbered references. What they say
follows the report's input, not one plant: the delay equation is written with the problem's
own number of delays and their names; the map paragraph is the one-delay or the two-delay
method (or says that three or more delays have no map); the twin paragraph names the twin the
simulations ran on (the nonlinear cart-pendulum only for that plant, the linear sampled-data
twin for every other feedback-form plant); the seed paper is cited only where the report uses
it: the cart-pendulum's model, or a reproduction of its claims. References are numbered in the
order they are first cited, and only the cited ones are listed.
"""

from __future__ import annotations

import re

__all__ = ["REFERENCES", "methods_view"]

#: The bibliography, by key; a paragraph cites with ``[key]`` or ``[key, key]``.
REFERENCES = {
    "olgac2002": 'N. Olgac, R. Sipahi, "An exact method for the stability analysis of '
    'time-delayed LTI systems", IEEE Trans. Automatic Control 47(5), 2002.',
    "sipahi2005": 'R. Sipahi, N. Olgac, "Complete stability robustness of third-order LTI '
    'multiple time-delay systems", Automatica 41, 2005.',
    "fazelinia2007": 'H. Fazelinia, R. Sipahi, N. Olgac, "Stability robustness analysis of '
    "multiple time-delayed systems using 'building block' concept\", IEEE Trans. Automatic "
    "Control 52(5), 2007.",
    "ergenc2007": 'A. F. Ergenc, N. Olgac, H. Fazelinia, "Extended Kronecker summation for '
    'cluster treatment of LTI systems with multiple delays", SIAM J. Control Optim. 46(1), 2007.',
    "olgac2005": "N. Olgac, A. F. Ergenc, R. Sipahi, \"'Delay scheduling': a new concept for "
    'stabilization in multiple delay systems", J. Vibration and Control 11, 2005.',
    "breda2005": 'D. Breda, S. Maset, R. Vermiglio, "Pseudospectral differencing methods for '
    'characteristic roots of delay differential equations", SIAM J. Sci. Comput. 27(2), 2005.',
    "seed": '"Full-state feedback control design with delay scheduling for cart-and-pendulum '
    'dynamics" (the seed paper).',
    "michiels2014": 'W. Michiels, S.-I. Niculescu, "Stability, Control, and Computation for '
    'Time-Delay Systems", SIAM, 2014.',
}

_CITE = re.compile(r"\[([a-z0-9_, ]+)\]")


def _delay_names(v: dict) -> list[str]:
    names = list(v.get("delay_names") or [])
    box = (v.get("problem") or {}).get("box") or []
    return names or [f"tau{k + 1}" for k in range(len(box))]


def _equation(names: list[str]) -> tuple[str, str]:
    """The delay equation and its characteristic equation, with the problem's delay names."""
    if not names:
        return "e'(t) = A0 e(t) + A1 e(t - tau)", "det(s I - A0 - A1 exp(-s tau)) = 0"
    terms = " + ".join(f"A{k + 1} e(t - {n})" for k, n in enumerate(names))
    chars = " - ".join(f"A{k + 1} exp(-s {n})" for k, n in enumerate(names))
    return f"e'(t) = A0 e(t) + {terms}", f"det(s I - A0 - {chars}) = 0"


def _paragraphs(v: dict, uses_paper: bool) -> list[dict]:
    """The method paragraphs, citations by key (numbered by :func:`methods_view`)."""
    t = v.get("method_topics") or {}
    prob = v.get("problem") or {}
    names = _delay_names(v)
    m = len(names)
    eq, char = _equation(names)
    lines = {"measurement": "measurement", "actuation": "actuation"}.get(
        v.get("line_kind"), "feedback"
    )
    count = {1: "one delay", 2: "two delays"}.get(m, f"{m} delays")
    out = []
    if t.get("maps"):
        if m == 1:
            text = (
                f"The closed loop with a delayed {lines} line is the LTI time-delay system "
                f"{eq}. Its roots on the imaginary axis are found exactly from a quadratic "
                f"eigenvalue problem in z = exp(-i omega {names[0]}); each crossing (omega, "
                f"phase) repeats at every 2 pi / omega of delay with the same direction of "
                f"crossing [olgac2002], so the unstable-root count is carried from the "
                f"delay-free system along the delay axis and the stable intervals are where it "
                f"is zero."
            )
        elif m == 2:
            text = (
                f"The closed loop with {count} on its {lines} lines is the LTI "
                f"multiple-time-delay system {eq}. Every delay point where a characteristic "
                f"root sits on the imaginary axis lies on a kernel curve or on one of its "
                f"offspring, and the direction in which the root crosses is the same on a "
                f"kernel point and on all its offspring [olgac2002, fazelinia2007]. The kernel "
                f"is traced in the spectral delay space by the Kronecker-sum eigenvalue problem "
                f"[fazelinia2007, ergenc2007], each point polished by Newton's method; the "
                f"unstable-root count is carried from the delay-free system across the curves, "
                f"and the stable pockets are the regions where it is zero."
            )
        else:
            text = (
                f"The closed loop with {count} on its {lines} lines is the LTI "
                f"multiple-time-delay system {eq}. An exact map is computed for one and two "
                f"delays only: with {m} delays the named points are classified by certified "
                f"rightmost roots (every root right of a cut left of the imaginary axis, "
                f"counted by the argument principle) [michiels2014]."
            )
        title = (
            "Exact stability maps: Cluster Treatment of Characteristic Roots"
            if m <= 2
            else "Stability at the named points"
        )
        out.append({"title": title, "text": text})
    if t.get("dominant"):
        check = (
            "The number of roots found in the right half plane is checked against the CTCR "
            "count at the same point."
            if m <= 2
            else "The number of roots found in the right half plane is checked against the "
            "argument-principle count at the same point."
        )
        out.append(
            {
                "title": "Rightmost roots",
                "text": "The rightmost characteristic roots come from a pseudospectral "
                "(Chebyshev) discretisation of the infinitesimal generator of the delay "
                f"equation [breda2005], each root polished by Newton's method on {char}. " + check,
            }
        )
    if t.get("design"):
        out.append(
            {
                "title": "Gain design",
                "text": "A gain is chosen for the delay-free plant, its map is computed, and "
                "the gain is scaled or re-designed until its stable region suits the likely "
                "delays and leaves room for delay scheduling [olgac2005"
                + (", seed]" if uses_paper else "]")
                + "; every candidate is graded by its certified rightmost root.",
            }
        )
    if t.get("schedule"):
        out.append(
            {
                "title": "Delay scheduling",
                "text": "The inherent delays are prolonged (never shortened), on the sample "
                "grid, into a stable region, at the point with the best rightmost root and "
                "enough distance to the region's edge [olgac2005].",
            }
        )
    if t.get("simulation"):
        period = prob.get("sample_period")
        hold = (
            f"the sample period of {period:g} {v['u']['time']}"
            if isinstance(period, (int, float)) and "u" in v
            else "the problem's sample period"
        )
        if prob.get("model") == "cart_pendulum":
            text = (
                "Tracking and disturbance rejection are simulated on a sampled-data model of "
                "the rig: the nonlinear cart-pendulum with friction, the sample period and "
                "inherent loop delay of the experiment, delays realised as hold buffers of "
                "whole samples, and quantised encoders [seed]."
            )
        else:
            text = (
                "Tracking and disturbance rejection are simulated on the linear sampled-data "
                f"twin of the plant: its state-space model (A, B) discretised exactly with "
                f"{hold} and a zero-order hold on the inputs, measurements with seeded noise "
                f"and quantisation, and the delays realised as buffers of whole samples on "
                f"the {lines} lines (the hold adds about half a sample to every line)."
            )
        out.append({"title": "Digital twin", "text": text})
    if v.get("reproduction") or v.get("variants") or v.get("readings"):
        out.append(
            {
                "title": "Reproduction of the paper",
                "text": "Each claim of the seed paper [seed] is recomputed from its model as "
                "printed (misprints corrected) by the methods above, and a stated rule decides "
                "whether the two agree; the paper's numbers are never copied into the result. "
                "The reproduction is the appendix.",
            }
        )
    return out


def methods_view(v: dict, extra=()) -> tuple[list[dict], list[str]]:
    """The methods section of the view ``v`` (built by :func:`reports.view.build_view`):
    ``([{"title", "text"}], [reference])``, the citations numbered in order of first use;
    ``extra`` holds the input's own method notes (``result["methods"]``), shown after."""
    prob = v.get("problem") or {}
    uses_paper = prob.get("model") == "cart_pendulum" or bool(
        v.get("reproduction") or v.get("variants") or v.get("readings")
    )
    paras = _paragraphs(v, uses_paper)
    order: list[str] = []

    def number(match) -> str:
        keys = [k.strip() for k in match.group(1).split(",")]
        if not all(k in REFERENCES for k in keys):
            return match.group(0)  # not a citation
        for k in keys:
            if k not in order:
                order.append(k)
        return "[" + ", ".join(str(order.index(k) + 1) for k in keys) + "]"

    out = [{"title": p["title"], "text": _CITE.sub(number, p["text"])} for p in paras]
    out += [{"title": m.get("title", ""), "text": m.get("text", "")} for m in extra or []]
    return out, [REFERENCES[k] for k in order]
