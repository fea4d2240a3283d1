"""The main job: the paper's cart-pendulum analysed end to end.

For now: the exact CTCR maps of case I and case II (figures and JSON). Each stage adds its
results to one plain-data ``result`` dictionary that the report presents.
"""

from __future__ import annotations

import time
from pathlib import Path

from ctcr.serialize import map_to_dict
from ctcr.stability_map import stability_map
from problems.load import load_problem

__all__ = ["run_paper"]


def run_paper(out: Path, progress=print) -> dict:
    """Run the paper's cases into ``out``; return the result dictionary (also written as JSON)."""
    from reports.figures import stability_map_figure
    out = Path(out)
    result = {"cases": {}}
    for key, fig in (("case_i", "fig3_map_case_i.png"), ("case_ii", "fig4_map_case_ii.png")):
        prob = load_problem(key)
        t0 = time.perf_counter()
        m = stability_map(prob.system, prob.box_list)
        dt = time.perf_counter() - t0
        progress(f"{prob.title}: map in {dt:.2f} s, {len(m.pockets)} pocket(s), "
                 f"stable area {m.stable_area:.5f} s^2")
        d = map_to_dict(m)
        d["points"] = {name: m.query(p).__dict__ for name, p in prob.points.items()}
        d["seconds"] = dt
        result["cases"][key] = {"title": prob.title, "alpha": prob.alpha,
                                "K": prob.K.tolist(), "map": d, "figures": {"map": fig},
                                "problem_sha256": prob.sha256}
        stability_map_figure(m, out / fig, title=prob.title, points=prob.points)
    return result
