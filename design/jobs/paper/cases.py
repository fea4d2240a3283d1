"""The paper's two cases mapped and scheduled: what the main job and the readings share."""

from __future__ import annotations

import time

from ctcr.serialize import map_to_dict
from ctcr.stability_map import stability_map

from design.scheduling.schedule import schedule_delays

__all__ = ["case_map", "case_schedules"]


def case_map(prob) -> tuple:
    """The exact CTCR map of a case (stage 1): (map, {point name:
    :class:`ctcr.protocol.PointVerdict`} at every named point, the map's report data with those
    verdicts and the seconds it took)."""
    t0 = time.perf_counter()
    m = stability_map(prob.system, prob.box_list)
    verdicts = {n: m.query(p) for n, p in prob.points.items()}
    d = map_to_dict(m)
    d["points"] = {n: v.__dict__ for n, v in verdicts.items()}
    d["seconds"] = time.perf_counter() - t0
    return m, verdicts, d


def case_schedules(case_i, case_ii, m1, m2) -> dict:
    """The schedules the reproduction reads (stage 3): case II from its inherent delays, from P5
    and from P6, case I from its inherent delays; +-2 samples of jitter margin, on case II's
    sample grid."""
    Ts = case_ii.sample_period
    schedules = {}
    for name, start in (
        ("inherent", case_ii.inherent),
        ("P5", case_ii.points["P5"]),
        ("P6", case_ii.points["P6"]),
    ):
        schedules[name] = schedule_delays(m2, case_ii.system, start, Ts, margin_samples=2)
    schedules["case_i inherent"] = schedule_delays(
        m1, case_i.system, case_i.inherent, Ts, margin_samples=2
    )
    return schedules
