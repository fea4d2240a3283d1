"""A whole design: nominal gain, candidate search, grading, choice and schedule."""

from __future__ import annotations

import time
from dataclasses import replace

from ctcr.errors import InputError

from design.grading.grader import candidate_key, choose_best, grade_all
from design.nominal.gains import nominal_design
from design.grading.results import DesignResult, DesignStatus
from design.search.area import alpha_search, structured_search
from design.search.spec import parse_design

__all__ = ["run_design"]


def run_design(problem, executor, spec=None) -> DesignResult:
    """Run the problem's [design] table (its plain data, ``.to_dict()``, for JSON and the
    report)."""
    if problem.form != "feedback":
        raise InputError("design", problem.title, "needs a feedback-form problem (plant and K)")
    if problem.inherent is None or problem.sample_period is None:
        raise InputError(
            "delays.inherent",
            problem.inherent,
            "a design needs inherent delays and a sample period",
        )
    spec = spec or parse_design(problem)
    t0 = time.perf_counter()
    nom = nominal_design(problem, spec.nominal)
    K = nom.K
    settings = spec.grading_settings()
    if spec.kind in ("abscissa", "joint"):
        return _run_mode(problem, executor, spec, nom, t0)
    if spec.kind == "alpha":
        # alpha is read as in the problem file, K' = alpha K0, when the nominal is the given
        # gain; a designed nominal gain is scaled itself
        base = problem.K0 if nom.method == "given" else K
        search = alpha_search(problem, base, spec, executor)
    elif spec.kind == "structured":
        search = structured_search(problem, K, spec, executor)
    else:
        key = candidate_key(problem, K, settings)
        g = replace(grade_all(executor, [(problem, K, settings, nom.method)], [key])[0], key=key)
        search = {
            "kind": "none",
            "candidates": [g],
            "best": choose_best([g], spec.choose),
            "evaluations": 1,
        }
    best = search["best"]
    return DesignResult(
        problem=problem.title,
        problem_sha256=problem.sha256,
        nominal=nom.to_dict(),
        spec=_spec_summary(spec, _RECORDED),
        search={k: v for k, v in search.items() if k not in ("candidates", "best")},
        candidates=search["candidates"],
        best=best,
        status=DesignStatus.OK if best is not None else DesignStatus.NO_FEASIBLE_CANDIDATE,
        computed=executor.computed,
        reused=executor.reused,
        seconds=time.perf_counter() - t0,
    )


def _run_mode(problem, executor, spec, nom, t0) -> DesignResult:
    """The abscissa and joint modes: the search's typed result, kept as plain data in
    ``search``; ``best`` a plain dict."""
    from design.search.abscissa import abscissa_search
    from design.search.joint import joint_search

    workers = 1 if getattr(executor, "dask_address", None) else getattr(executor, "workers", 1)
    # The start: the gain in use (alpha K0) when the nominal is the problem's own K.
    K = problem.K if nom.method == "given" else nom.K
    if spec.kind == "abscissa":
        res = abscissa_search(problem, K, spec, workers).to_dict()
        ok = res["status"] == "ok"
        best = (
            {
                "label": f"abscissa, start {res['best_start']}",
                "K": res["K"],
                "points": res["points"],
                "re_sdom": res["re_sdom"],
                "active_bounds": res["active_bounds"],
                "on_bound": res["on_bound"],
                "verification": res["verification"],
            }
            if ok
            else None
        )
    else:
        res = joint_search(problem, K, spec, workers).to_dict()
        ok = res["status"] == "ok"
        win = next((r for r in res["routes"] if r["route"] == res["winner"]), None)
        best = (
            dict(win, label=f"joint, route {res['winner']}", verification=res["verification"])
            if ok and win
            else None
        )
    return DesignResult(
        problem=problem.title,
        problem_sha256=problem.sha256,
        nominal=nom.to_dict(),
        spec=_spec_summary(spec, _RECORDED_MODES),
        search=res,
        candidates=[],
        best=best,
        status=DesignStatus.OK if ok else DesignStatus(res["status"]),
        computed=0,
        reused=0,
        seconds=time.perf_counter() - t0,
    )


#: The settings a design result records (alpha/structured/none; abscissa/joint), in order.
_RECORDED = ("choose", "kind", "weights", "constraints", "margin_samples", "twin_duration")
_RECORDED_MODES = (
    "choose",
    "kind",
    "constraints",
    "margin_samples",
    "twin_duration",
    "starts",
    "seed",
    "spread",
)


def _spec_summary(spec, names) -> dict:
    """The settings of ``spec`` that a design result records, in the order given."""
    return {n: getattr(spec, n) for n in names}
