"""Execution: the only place that starts processes (a local pool or a Dask cluster for maps of
tasks, :func:`background` for one-off work beside the caller), the content-keyed store of
finished results, atomic file writes and the one-BLAS-thread rule."""

from design.execution.atomic import atomic_path, write_json, write_text
from design.execution.background import background
from design.execution.pool import Executor
from design.execution.store import PLAIN, CandidateStore, Codec
from design.execution.threads import limit_blas_threads

__all__ = [
    "CandidateStore",
    "Executor",
    "background",
    "Codec",
    "PLAIN",
    "atomic_path",
    "write_json",
    "write_text",
    "limit_blas_threads",
]
