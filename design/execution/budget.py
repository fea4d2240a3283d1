"""Bounds on what a command may use: estimates before the work, hard limits during it.

Every costly command (``map``, ``stability``, ``roots``, ``simulate``, ``design``, ``schedule``,
``whatif``, ``report``) takes ``--max-memory`` and ``--max-seconds``. Before the work, the
command prices it (:mod:`ctcr.cost` for maps and roots, :func:`check_simulation` for the twin,
:func:`check_grades` for a what-if's grades, :func:`check_schedule`) and refuses at once,
with a one-line :class:`ctcr.errors.InputError` naming the field to change, when the estimate
exceeds a bound. While the work runs the same bounds hold as hard limits (:func:`enforced`): the
address space of the process is capped (``RLIMIT_AS``; a failed allocation is a MemoryError, which
the command line reports in one line) and a timer raises :class:`TimeUp` when the time is over.
"""

from __future__ import annotations

import contextlib
import math
import os
import re
import resource
import signal
import sys
import threading

import numpy as np

from ctcr.cost import Cost, Limits, map_check, map_cost, roots_cost
from ctcr.errors import InputError
from ctcr.point import reach_check

__all__ = [
    "DEFAULT_MEMORY",
    "DEFAULT_SECONDS",
    "TimeUp",
    "add_arguments",
    "limits_from",
    "enforced",
    "progress",
    "check_simulation",
    "check_grades",
    "check_schedule",
    "parse_size",
    "parse_seconds",
    "YEAR",
    "ADDRESS_SPACE",
]


def _physical_memory() -> float:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8e9


#: Default memory bound: 4 GB, or a quarter of the machine if that is less. Every problem of the
#: paper needs under 0.3 GB (measured peaks, tests/benchmarks/bench_resources.py); a quarter
#: leaves a shared machine to the others.
DEFAULT_MEMORY = min(4e9, 0.25 * _physical_memory())
#: Default time bound of the analysis commands: 15 minutes. The paper's maps take under a
#: second, its point queries seconds; a longer run is a deliberate one (``--max-seconds``).
#: ``design`` and ``whatif`` have no default time bound: they run many maps, keep every finished
#: candidate in their store and resume after an interruption.
DEFAULT_SECONDS = 900.0
UNBOUNDED_TIME = ("design", "whatif", "report")
#: The hard time limit fires this much after the soft one if the process is stuck in one long
#: LAPACK call (the soft timer is only seen between Python bytecodes): 10 % and at least 5 s.
GRACE = (0.1, 5.0)
# Virtual address space reserved but never touched (thread stacks, malloc arenas, the BLAS
# buffer): the hard memory limit is the address space at the start plus the bound plus this.
RESERVED = 256e6


class TimeUp(BaseException):
    """The time bound of a command ran out (a BaseException: no ``except Exception`` hides it)."""

    def __init__(self, seconds: float, done: str):
        self.seconds = seconds
        self.done = done
        super().__init__(
            f"the time bound of {seconds:g} s ran out{done}; give a larger "
            f"--max-seconds, or less work"
        )


_SIZE = re.compile(r"^\s*([0-9.eE+]+)\s*([kKmMgGtT]?)[bB]?\s*$")


#: A time bound beyond a year is no bound (said so): no command is meant to run that long, and
#: the timers cannot hold such spans (``--max-seconds 1e308`` overflowed them).
YEAR = 365.25 * 86400.0
#: A memory bound beyond the address space a process can have (128 TiB of user space on x86-64
#: Linux) is no bound (said so): it could never be reached, and as a resource limit it overflowed
#: a C long (``--max-memory 1e30``).
ADDRESS_SPACE = float(2**47)


def _note(text: str) -> None:
    sys.stderr.write(f"delaysched: note: {text}\n")


def parse_size(text, field: str = "--max-memory") -> float | None:
    """'4G', '500M', '2e9' as bytes (decimal units), or an InputError naming ``field``.

    A size beyond :data:`ADDRESS_SPACE` (``1e30``, ``inf``) is None, no bound, with a note on
    stderr saying so.
    """
    m = _SIZE.match(str(text)) or _SIZE.match(str(text).lower().replace("inf", "1e999", 1))
    try:
        v = (
            float(m.group(1)) * {"": 1, "k": 1e3, "m": 1e6, "g": 1e9, "t": 1e12}[m.group(2).lower()]
            if m
            else math.nan
        )
    except ValueError:
        v = math.nan
    if not v > 0:  # NaN, zero or negative
        raise InputError(field, text, "must be a positive size such as 4G, 500M or 2e9")
    if v > ADDRESS_SPACE:
        _note(
            f"{field} {text} is beyond any process's address space "
            f"({ADDRESS_SPACE / 1e12:.3g} TB): no memory bound"
        )
        return None
    return v


def parse_seconds(text, field: str = "--max-seconds") -> float | None:
    """A positive number of seconds, or None (no bound) beyond a year; InputError otherwise.

    A bound beyond :data:`YEAR` (``1e308``, ``inf``) is None, with a note on stderr saying so.
    """
    try:
        s = float(text)
    except (TypeError, ValueError):
        s = math.nan
    if not s > 0:
        raise InputError(field, text, "must be a positive number of seconds")
    if s > YEAR:
        _note(f"{field} {text} is beyond a year: no time bound")
        return None
    return s


def add_arguments(p):
    """``--max-memory`` and ``--max-seconds`` on a sub-command parser."""
    p.add_argument(
        "--max-memory",
        metavar="SIZE",
        help="memory bound, e.g. 8G (default "
        f"{DEFAULT_MEMORY / 1e9:.3g}G); refused at once if the estimate is above it",
    )
    p.add_argument(
        "--max-seconds",
        metavar="S",
        help=f"time bound in seconds (default {DEFAULT_SECONDS:g}; none for design, whatif "
        "and report)",
    )


def limits_from(args) -> Limits:
    """The bounds asked for on the command line, or the defaults.

    Read once per command line: the result is kept on ``args``, so that a note (a bound taken as
    none) is said once however many steps ask.
    """
    kept = getattr(args, "budget_limits", None)
    if isinstance(kept, Limits):
        return kept
    mem = getattr(args, "max_memory", None)
    secs = getattr(args, "max_seconds", None)
    b = DEFAULT_MEMORY if mem is None else parse_size(mem)
    if secs is None:
        s = None if getattr(args, "command", None) in UNBOUNDED_TIME else DEFAULT_SECONDS
    else:
        s = parse_seconds(secs)
    limits = Limits(s, b)
    try:
        args.budget_limits = limits
    except AttributeError:  # not a namespace that takes attributes: read again next time
        pass
    return limits


def _address_space() -> float:
    try:
        with open("/proc/self/statm") as f:
            return float(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, IndexError):
        return 0.0


class _Done:
    """What has been finished, for the message of :class:`TimeUp`."""

    text = ""


DONE = _Done()


@contextlib.contextmanager
def enforced(limits: Limits):
    """Hold ``limits`` as hard limits for the body; restore the previous state after.

    Memory: the soft RLIMIT_AS becomes the current address space + ``limits.bytes`` +
    :data:`RESERVED` (never above the hard limit); allocations past it raise MemoryError.
    Time: SIGALRM after ``limits.seconds`` raises :class:`TimeUp` (main thread only), and a
    watchdog ends the process (exit 1, one line) :data:`GRACE` later if that could not happen.
    """
    old_as = resource.getrlimit(resource.RLIMIT_AS)
    main = threading.current_thread() is threading.main_thread()
    old_handler, watchdog = None, None
    DONE.text = ""
    try:
        if limits.bytes is not None:
            want = int(_address_space() + limits.bytes + RESERVED)
            hard = old_as[1]
            if hard != resource.RLIM_INFINITY:
                want = min(want, hard)
            if old_as[0] == resource.RLIM_INFINITY or want < old_as[0]:
                resource.setrlimit(resource.RLIMIT_AS, (want, hard))
        if limits.seconds is not None and main:

            def alarm(signum, frame):
                raise TimeUp(limits.seconds, DONE.text)

            old_handler = signal.signal(signal.SIGALRM, alarm)
            signal.setitimer(signal.ITIMER_REAL, limits.seconds)
            late = limits.seconds * (1 + GRACE[0]) + GRACE[1]
            watchdog = threading.Timer(late, _hard_stop, (limits.seconds, late))
            watchdog.daemon = True
            watchdog.start()
        yield
    finally:
        if old_handler is not None:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old_handler)
        if watchdog is not None:
            watchdog.cancel()
        with contextlib.suppress(ValueError, OSError):
            resource.setrlimit(resource.RLIMIT_AS, old_as)
        DONE.text = ""


def _hard_stop(seconds, late):
    sys.stderr.write(
        f"delaysched: time bound: {TimeUp(seconds, DONE.text)} (stopped after "
        f"{late:g} s inside one long computation)\n"
    )
    sys.stderr.flush()
    os._exit(1)


def progress(items, desc: str, unit: str = "point"):
    """Iterate ``items``, with a tqdm bar on stderr when it is a terminal; record what is done."""
    items = list(items)
    bar = None
    if sys.stderr.isatty() and len(items) > 1:
        from tqdm import tqdm  # lazy: about 50 ms of start-up, only for a terminal

        bar = tqdm(total=len(items), desc=desc, unit=unit, leave=False, file=sys.stderr)
    try:
        for i, it in enumerate(items):
            DONE.text = f" ({i} of {len(items)} {unit}s done)"
            yield it
            if bar is not None:
                bar.update(1)
        DONE.text = f" ({len(items)} of {len(items)} {unit}s done)"
    finally:
        if bar is not None:
            bar.close()


# ------------------------------------------------------------------------------- the twin
# Per simulated sample, measured on the cart-pendulum twin (100 s at 1 kHz: +1.4 s and +135 MB
# over a 1 s run, i.e. 14 us and 1.35 kB per sample); the impulse scenario runs twice, and the
# figures and CSV copy the series: rounded up to 40 us and 4 kB.
SAMPLE_SECONDS = 4e-5
SAMPLE_BYTES = 4e3
# Classical RK4 is stable for h |lambda| up to 2.78 on the negative real axis (2.83 on the
# imaginary axis; Hairer & Wanner, Solving ODEs II, section IV.2): the twin's steps must stay
# inside for the plant's fastest mode, or the integration itself diverges.
RK4_LIMIT = 2.78


def check_simulation(
    problem, duration: float, settings, limits: Limits, duration_field: str = "--duration"
) -> Cost:
    """Price a twin run (samples = duration / Ts) and check that its integrator is stable.

    ``settings`` None: the twin is discretised exactly (the linear twin), no integrator check.

    Raises
    ------
    InputError
        ``delays.sample_period`` when h = Ts / substeps puts the plant's fastest mode beyond the
        RK4 stability limit; ``duration_field`` when the run would exceed the bounds.
    """
    ts = problem.sample_period if problem.sample_period is not None else 1e-3
    nsub = int(getattr(settings, "substeps", 1))
    t = problem.units.time  # the problem's own unit of time (its sample period and duration)
    if settings is not None and problem.plant_A is not None:
        rate = float(np.max(np.abs(np.linalg.eigvals(problem.plant_A))))
        if rate * ts / nsub > RK4_LIMIT:
            raise InputError(
                "delays.sample_period",
                ts,
                f"is too long for the twin's "
                f"integrator: {nsub} RK4 step(s) per sample of {ts / nsub:g} {t}, "
                f"and the plant's fastest mode {rate:.3g} 1/{t} needs steps under "
                f"{RK4_LIMIT / rate:.3g} {t}; use a sample period below "
                f"{RK4_LIMIT * nsub / rate:.3g} {t} (or more simulation.substeps)",
            )
    samples = duration / ts
    cost = Cost(
        SAMPLE_SECONDS * samples,
        150e6 + SAMPLE_BYTES * samples,
        f"{samples:.3g} samples of {ts:g} {t}",
    )
    limits.check(
        cost,
        duration_field,
        duration,
        f"a --duration under {_affordable(limits, ts):.3g} {t} fits",
    )
    return cost


def _affordable(limits, ts):
    n = math.inf
    if limits.bytes is not None:
        n = min(n, (limits.bytes - 150e6) / SAMPLE_BYTES)
    if limits.seconds is not None:
        n = min(n, limits.seconds / SAMPLE_SECONDS)
    return max(n, 0.0) * ts


# ------------------------------------------------------------------------- grades, schedules
#: Memory per graded what-if row held until the end (its task, result, stored entry and the
#: JSON): a what-if of 10^6 steps grew to 2.9 GB before it was priced (issue 22), 2.9 kB a
#: row; rounded up.
ROW_BYTES = 4e3
#: Seconds of one grade beyond its map: the schedule's search (tens of rightmost-root
#: evaluations at a fixed size), the certified roots of the chosen point and the bookkeeping;
#: measured from what-ifs of 3 and 9 steps on one worker (the difference over 6 grades):
#: 1.1 s per grade on dc_servo and 2.7 s on maglev; 1.5 s prices both within 2 x.
GRADE_SECONDS = 1.5


def grade_cost(problem) -> Cost:
    """One grade of a gain of ``problem``'s size: its map over the box (one or two delays;
    :func:`ctcr.cost.map_cost` before the kernel, the least it can cost), the certified
    rightmost roots at one point (:func:`ctcr.cost.roots_cost`) and the rest of the grade
    (:data:`GRADE_SECONDS`)."""
    s = problem.system
    c = roots_cost(s.A0.shape[0]) + Cost(GRADE_SECONDS, 150e6, "the schedule's search")
    if s.m <= 2:
        c = map_cost(s, np.array([float(b[1]) for b in problem.box_list])) + c
    return c


def check_grades(problem, rows: int, limits: Limits, processes: int, field: str) -> Cost:
    """Price ``rows`` grades on ``processes`` workers; refuse at once beyond ``limits``.

    Raises
    ------
    ctcr.cost.CostError
        Naming ``field`` (the option that sets the number of grades) when the price, or the
        memory of ``rows`` results (:data:`ROW_BYTES` each), exceeds the bounds.
    """
    one = grade_cost(problem)
    rows = max(int(rows), 0)
    cost = Cost(
        one.seconds * rows / max(processes, 1),
        max(one.bytes, 150e6 + ROW_BYTES * rows),
        f"{rows:.3g} grades of ~{one.seconds:.3g} s each on {processes} worker(s)",
        (one.seconds_max or one.seconds) * rows / max(processes, 1),
    )
    fit = math.inf
    if limits.seconds is not None and one.seconds > 0:
        fit = limits.seconds * max(processes, 1) / one.seconds
    if limits.bytes is not None:
        fit = min(fit, (limits.bytes - 150e6) / ROW_BYTES)
    advice = f"fewer steps ({max(int(fit), 0)} grades fit), or larger bounds"
    return limits.check(cost, field, rows, advice)


def check_schedule(problem, inherent, limits: Limits) -> Cost:
    """Price a delay schedule before it starts; refuse at once beyond ``limits``.

    One or two delays: the map over the box before its kernel (:func:`ctcr.cost.map_check`);
    three or more: the certified roots must reach the inherent point
    (:func:`ctcr.point.reach_check`). Then the certified roots at the chosen point.
    """
    s = problem.system
    if s.m <= 2:
        map_check(s, problem.box_list, "analysis.box", limits)
    else:
        reach_check(s, [inherent], limits)
    c = roots_cost(s.A0.shape[0])
    return limits.check(c, "system", f"{s.A0.shape[0]} states", "fewer states, or larger bounds")
