"""The seed paper's claims, as data: what it says at each point, and its printed numbers.

The main job (:mod:`design.jobs.paper.job`) decides each claim from its own computations by the
rule named here; nothing of a claim's verdict or of a computed value is stored in this module.
Points are the ones of the paper's problem files (``problems/case_i.toml``, ``case_ii.toml``).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "Claim",
    "CLAIMS",
    "PAPER_RE_SDOM",
    "PAPER_VERDICTS",
    "claim",
    "says",
    "printed_decimals",
    "matches_printed",
]

#: Re s_dom (1/s) as printed in the paper's section V (compared at the decimals printed:
#: two, P4 one; :func:`matches_printed`).
PAPER_RE_SDOM = {("case_i", "P2"): -0.38, ("case_ii", "P3"): -1.02, ("case_ii", "P4"): -0.8}

#: What the paper says of each named point, per case: (verdict, where it says so).
PAPER_VERDICTS = {
    "case_i": {
        "P1": ("stable", "Figs. 3, 5"),
        "P2": ("stable", "section V"),
        "Q": ("unstable", "section IV"),
    },
    "case_ii": {
        "P1": ("stable", "Figs. 4, 6"),
        "P3": ("stable", "section V"),
        "P4": ("stable", "section V"),
        "P5": ("stable", "section V"),
        "P6": ("unstable", "section IV"),
        "P7": ("stable", "section IV"),
        "Q": ("stable", "section IV"),
    },
}


def says(case: str, point: str) -> str:
    """The paper's verdict at a named point of a case ("stable" or "unstable")."""
    return PAPER_VERDICTS[case][point][0]


def printed_decimals(value: float) -> int:
    """The decimals a printed value has: one when it is a whole number of tenths, else two."""
    return 2 if abs(value * 10 - round(value * 10)) > 1e-9 else 1


def matches_printed(case: str, point: str, re) -> bool | None:
    """Whether Re s_dom ``re`` (1/s) rounds to the paper's printed value at the decimals it is
    printed with; None when there is no computed value."""
    paper = PAPER_RE_SDOM[case, point]
    return None if re is None else round(re, printed_decimals(paper)) == paper


@dataclass(frozen=True)
class Claim:
    """One claim of the paper: its id, the sentence, what the paper says, and the case/point."""

    id: str
    claim: str
    paper: str
    case: str | None = None
    point: str | None = None


CLAIMS = (
    Claim(
        "p1_stable",
        "P1 (0.020, 0.010) is stable in case I and case II",
        "stable in both (Figs. 3, 4; experiments Figs. 5, 6)",
        point="P1",
    ),
    Claim("p2_re", "Case I, P2 (0.005, 0.005): Re s_dom", "-0.38 1/s", "case_i", "P2"),
    Claim(
        "p2_fastest",
        "Case I: P2 is the fastest point (tau >= inherent delays)",
        "P2, the inherent-delay point",
        "case_i",
    ),
    Claim(
        "p3_re", "Case II, P3 (0.03, 0.07): Re s_dom", "-1.02 1/s (the best point)", "case_ii", "P3"
    ),
    Claim("p3_fastest", "Case II: P3 is the fastest point", "P3", "case_ii"),
    Claim(
        "p4_stable_re",
        "Case II, P4 (0.025, 1.06): stable, Re s_dom",
        "stable, -0.8 1/s, almost as fast as P3",
        "case_ii",
        "P4",
    ),
    Claim(
        "p5_stable",
        "Case II, P5 (0.01, 0.80): stable, in the pocket of P4",
        "stable; rescheduling P5 to P4 speeds it up",
        "case_ii",
        "P5",
    ),
    Claim(
        "p5_schedule", "Scheduling from P5 beats P5 inside the pocket of P4", "P5 -> P4", "case_ii"
    ),
    Claim(
        "p6_p7",
        "Case II: P6 (0.03, 0.50) unstable, P7 (0.10, 1.00) stable",
        "P6 unstable; prolonging to P7 recovers stability",
        "case_ii",
    ),
    Claim(
        "q_cases",
        "(0.2, 1.0): case I unstable, case II stable",
        "case I unstable, case II stable",
        point="Q",
    ),
    Claim(
        "fig3",
        "Fig. 3: case I has one small pocket at the origin",
        "one small stable region at the origin",
        "case_i",
    ),
    Claim(
        "fig4",
        "Fig. 4: case II has a pocket at the origin and one near tau2 = 1 s",
        "two pockets, larger stable zone",
        "case_ii",
    ),
    Claim(
        "fig56",
        "Figs. 5, 6: at P1 the case I gain tracks better than case II",
        "case II tracks worse, errors still acceptable",
    ),
    Claim(
        "fig9_similar",
        "Fig. 9: similar disturbance rejection at P3 and P4",
        "similar rejection (Re s_dom -1.02 and -0.8)",
        "case_ii",
    ),
    Claim(
        "fig9_roots",
        "Fig. 9: the disturbance decay follows the rightmost roots",
        "in agreement with the rightmost pole locations",
        "case_ii",
    ),
)

_BY_ID = {c.id: c for c in CLAIMS}


def claim(claim_id: str) -> dict:
    """The claim's fixed fields as a row of the reproduction table (no verdict yet)."""
    c = _BY_ID[claim_id]
    row = {"id": c.id, "claim": c.claim, "paper": c.paper}
    if c.point is not None:
        row["point"] = c.point
    if c.case is not None:
        row["case"] = c.case
    return row
