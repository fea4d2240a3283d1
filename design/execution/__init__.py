"""Execution of candidate sweeps: a local process pool or a Dask cluster, a content-keyed store
of finished candidates, atomic file writes and the one-BLAS-thread rule."""

from .atomic import atomic_path, write_json, write_text
from .pool import CandidateStore, Executor, evaluate_one
from .threads import limit_blas_threads

__all__ = [
    "CandidateStore",
    "Executor",
    "evaluate_one",
    "atomic_path",
    "write_json",
    "write_text",
    "limit_blas_threads",
]
