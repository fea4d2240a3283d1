"""One design: the nominal gain, one search strategy, every candidate graded, the choice.

:func:`design` is the single entry point: a problem file's ``[design]`` table and a notebook
reach the same objects (``design(problem)`` runs the file's search; ``design(problem,
Abscissa(entries=...))`` another one with the file's common settings). Whatever the search and
the number of delays, the result is a :class:`~design.grading.results.DesignResult` whose
candidates are :class:`~design.grading.results.Candidate` objects, each graded through the
executor (so local processes or Dask, and the content-keyed store with its resume, serve every
mode alike).
"""

from __future__ import annotations

import time
from dataclasses import replace

from ctcr.errors import InputError

from design.execution.pool import Executor
from design.grading.results import DesignResult, DesignStatus
from design.nominal.gains import nominal_design
from design.search.base import Search, SearchContext, search_class
from design.search.spec import DesignSpec, parse_design

__all__ = ["design", "run_design"]


def design(problem, search: Search | str | None = None, *, executor=None, spec=None):
    """Design a gain for ``problem`` with ``search`` (module docstring).

    Parameters
    ----------
    problem : Problem
        A feedback-form problem with inherent delays and a sample period.
    search : Search, str or None
        A search strategy object (``Alpha(...)``, ``Area(...)``, ``Abscissa(...)``,
        ``Joint(...)``, ``Front(...)``, ``Given()``), a kind name (its defaults), or None for the
        problem file's own ``[design.search]``.
    executor : design.execution.Executor, optional
        Where candidates are graded (default: a local executor of one process per core, closed
        after the design).
    spec : DesignSpec, optional
        The common settings (default: the problem file's ``[design]``).

    Returns
    -------
    DesignResult
    """
    if problem.form != "feedback":
        raise InputError("design", problem.title, "needs a feedback-form problem (plant and K)")
    if problem.inherent is None or problem.sample_period is None:
        raise InputError(
            "delays.inherent",
            problem.inherent,
            "a design needs inherent delays and a sample period",
        )
    spec = spec if spec is not None else parse_design(problem)
    if not isinstance(spec, DesignSpec):
        raise InputError("spec", spec, "must be a DesignSpec")
    if isinstance(search, str):
        search = search_class(search)()
    if search is not None:
        spec = replace(spec, search=search)
    spec.search.check(problem, spec)
    if executor is None:
        with Executor() as ex:
            return _run(problem, spec, ex)
    return _run(problem, spec, executor)


def _run(problem, spec: DesignSpec, executor) -> DesignResult:
    t0 = time.perf_counter()
    computed, reused = executor.computed, executor.reused
    nom = nominal_design(problem, spec.nominal)
    # the start: the gain in use (alpha K0) when the nominal is the problem's own K
    K = problem.K if nom.method == "given" else nom.K
    ctx = SearchContext(problem=problem, K=K, spec=spec, nominal=nom, executor=executor)
    out = spec.search.run(ctx)
    status = out.status or (
        DesignStatus.OK if out.best is not None else DesignStatus.NO_FEASIBLE_CANDIDATE
    )
    return DesignResult(
        problem=problem.title,
        problem_sha256=problem.sha256,
        nominal=nom.to_dict(),
        spec=spec.to_dict(),
        search=out.summary,
        candidates=list(out.candidates),
        best=out.best if status is DesignStatus.OK else None,
        status=status,
        computed=executor.computed - computed,
        reused=executor.reused - reused,
        seconds=time.perf_counter() - t0,
    )


def run_design(problem, executor=None, spec=None) -> DesignResult:
    """:func:`design` with the problem file's search (the older spelling, kept as an alias)."""
    return design(problem, executor=executor, spec=spec)
