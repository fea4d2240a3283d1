"""The seed paper's section V on the twin: tracking at P1 for both gain cases (Figs. 5, 6) and the
impulse at P3 and P4 of case II (Fig. 9)."""

from __future__ import annotations

from dataclasses import dataclass

from ctcr.errors import InputError
from design.twin import TwinSettings, simulate

__all__ = ["SectionV", "section_v"]


@dataclass(frozen=True)
class SectionV:
    """The paper's experiments on the twin: tracking at P1 for both gain cases (Figs. 5, 6) and
    the impulse at P3 and P4 of case II (Fig. 9). ``tracking`` and ``disturbance`` map a label
    to its :class:`design.twin.Simulation`."""

    tracking: dict
    disturbance: dict

    def to_dict(self) -> dict:
        return {
            "tracking": {k: r.to_dict() for k, r in self.tracking.items()},
            "disturbance": {k: r.to_dict() for k, r in self.disturbance.items()},
        }


def section_v(
    case_i,
    case_ii,
    *,
    tracking_duration: float = 10.0,
    impulse_duration: float = 30.0,
    tracking_point: str = "P1",
    impulse_points=("P3", "P4"),
    settings: TwinSettings | None = None,
) -> SectionV:
    """Run the experiments of section V on the twin (the named points come from the problems).

    The impulse runs last 30 s by default: at P4 of case II the dominant time constant is about
    11 s (Re s = -0.093), so a 10 s run would show only the start of the decay.
    """
    for name, prob in (("case_i", case_i), ("case_ii", case_ii)):
        if tracking_point not in prob.points:
            raise InputError("tracking_point", tracking_point, f"is not a named point of {name}")
    for pt in impulse_points:
        if pt not in case_ii.points:
            raise InputError("impulse_points", pt, "is not a named point of case_ii")
    tracking = {
        label: simulate(
            prob,
            at=prob.points[tracking_point],
            scenario="tracking",
            duration=tracking_duration,
            settings=settings,
        )
        for label, prob in (("case I", case_i), ("case II", case_ii))
    }
    disturbance = {
        pt: simulate(
            case_ii,
            at=case_ii.points[pt],
            scenario="impulse",
            duration=impulse_duration,
            settings=settings,
        )
        for pt in impulse_points
    }
    return SectionV(tracking, disturbance)
