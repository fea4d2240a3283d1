"""One design: the nominal gain, one search strategy, every candidate graded, the choice.

:func:`design` is the single entry point: a problem file's ``[design]`` table and a notebook
reach the same objects (``design(problem)`` runs the file's search; ``design(problem,
Abscissa(entries=...))`` another one with the file's common settings). Whatever the search and
the number of delays, the result is a :class:`~design.grading.results.DesignResult` whose
candidates are :class:`~design.grading.results.Candidate` objects, each graded through the
executor (so local processes or Dask, and the content-keyed store with its resume, serve every
mode alike).

No store content can choose the answer: every entry is checked before it is used
(:mod:`design.execution.store`, :func:`design.grading.grader.decode_grade` and
:func:`~design.grading.grader.check_grade`), and the grades the answer rests on (:func:`chosen`:
the best and its gain's other points, or every candidate when there is no design) are
recomputed with the store bypassed whenever the store served them (:class:`ServedTasks`). One
that differs is set aside with a warning, the recomputed grade takes its place and the search
runs again on the healed store (its other results reused), until the answer rests on grades
that were computed or verified in this run. A resumed design so costs one grading more.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

from ctcr.errors import InputError

from design.execution.pool import Executor
from design.execution.store import PLAIN
from design.grading.results import DesignResult, DesignStatus
from design.nominal.gains import nominal_design
from design.search.base import Search, SearchContext, search_class
from design.search.spec import DesignSpec, parse_design

__all__ = ["ServedTasks", "chosen", "design", "first_difference", "run_design"]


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
    served = ServedTasks(executor)
    ctx = SearchContext(problem=problem, K=K, spec=spec, nominal=nom, executor=served)
    out = spec.search.run(ctx)
    # the choice is made from grades the store may have served: each chosen one is recomputed
    # (the store bypassed); one that differs is set aside, replaced and the choice made again
    # (every round fixes one more entry, so the rounds end)
    while served.reverify(chosen(out)):
        reused = executor.reused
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
        reused=executor.reused - reused,  # in the search whose choice stands
        seconds=time.perf_counter() - t0,
    )


def run_design(problem, executor=None, spec=None) -> DesignResult:
    """:func:`design` with the problem file's search (the older spelling, kept as an alias)."""
    return design(problem, executor=executor, spec=spec)


def chosen(out) -> list:
    """The candidates a search's outcome ``out`` rests its answer on: the best and every
    candidate of the same gain (a gain graded at several points is a design only if feasible at
    all of them); without a best, every candidate (any of them might have been the answer)."""
    if out.best is None:
        return list(out.candidates)
    K = out.best.K
    return [out.best] + [g for g in out.candidates if g is not out.best and g.K == K]


class ServedTasks:
    """The executor a search is handed: ``executor`` itself (every attribute is its), with the
    tasks whose results its store served remembered (key -> (function, task, codec)), so that
    the results a choice rests on can be recomputed (:meth:`reverify`); the warnings are the
    store's (:meth:`design.execution.CandidateStore.set_aside`)."""

    #: The relative agreement asked of a recomputed grade's numbers (a stored float is read
    #: back exactly and the grading is deterministic: on the machine that stored it the two are
    #: equal; 1e-7 leaves room for another machine's rounding and nothing for a changed result).
    RTOL = 1e-7

    def __init__(self, executor):
        self.executor = executor
        self.tasks: dict = {}
        self.verified: set = set()

    def __getattr__(self, name):
        if name == "executor":  # not set yet (a copy being made): no recursion
            raise AttributeError(name)
        return getattr(self.executor, name)

    def map(self, fn, tasks, keys=None, **kw):
        """:meth:`design.execution.Executor.map`, remembering the served tasks."""
        out = self.executor.map(fn, tasks, keys, **kw)
        store = self.executor.store
        if store is not None and keys is not None:
            for k, t, r in zip(keys, tasks, out):
                if k is not None and k in store.served and k not in self.verified:
                    self.tasks[k] = (fn, t, kw.get("codec", PLAIN), r)
        return out

    def reverify(self, candidates) -> bool:
        """Recompute what the store served of ``candidates`` (the store bypassed) and
        compare; every one that differs is set aside with a warning and the recomputed result
        stored in its place. True when one differed (the choice must be made again). (The
        descent behind an abscissa's gain is checked by the search itself:
        :func:`design.search.abscissa.recheck_chosen`.)"""
        keys = [g.key for g in candidates if g.key is not None]
        changed = False
        store = self.executor.store
        for k in dict.fromkeys(keys):
            if k in self.verified or k not in self.tasks:
                continue
            if k not in store.served:  # set aside and recomputed since it was served
                del self.tasks[k]
                continue
            fn, task, codec, stored = self.tasks.pop(k)
            self.verified.add(k)
            fresh = fn(task)
            diff = first_difference(
                _figures(codec.encode(stored)), _figures(codec.encode(fresh)), "result", self.RTOL
            )
            if diff is None:
                continue
            changed = True
            store.set_aside(k, f"its recomputation differs: {diff}", "stale")
            store.put(k, fresh, codec)
        return changed


#: What a grade's comparison leaves out: what the search sets (its name for the gain, its key,
#: its provenance and refinement marks) and the wall time.
_NOT_FIGURES = ("label", "key", "seconds", "provenance", "alpha", "ascent", "casadi")


def _figures(d):
    """The figures of a stored result that a recomputation must give again."""
    if not isinstance(d, dict):
        return d
    drop = _NOT_FIGURES if "label" in d and "K" in d else ("seconds",)
    return {k: v for k, v in d.items() if k not in drop}


def first_difference(a, b, where: str, rtol: float) -> str | None:
    """Where plain data ``a`` and ``b`` first differ (numbers to ``rtol``), or None."""
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b), key=str):
            if k not in a or k not in b:
                return f"{where}.{k} only in one"
            d = first_difference(a[k], b[k], f"{where}.{k}", rtol)
            if d is not None:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{where}: {len(a)} items, recomputed {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            d = first_difference(x, y, f"{where}[{i}]", rtol)
            if d is not None:
                return d
        return None
    said = f"{where}: {_short(a)}, recomputed {_short(b)}"
    if isinstance(a, bool) or isinstance(b, bool):
        return None if a is b else said
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return None if math.isclose(a, b, rel_tol=rtol, abs_tol=1e-12) else said
    return None if a == b and type(a) is type(b) else said


def _short(x) -> str:
    s = repr(x)
    return s if len(s) <= 40 else s[:37] + "..."
