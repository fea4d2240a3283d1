"""``delaysched simulate``: a sampled-data run of the plant's twin at one delay point.

The run goes through :func:`design.twin.simulate`: the cart-pendulum on its nonlinear twin
(the paper's rig, section V), every other feedback-form plant on the linear twin. The impulse
scenario reports the decay rate of the response beside ``-Re s_dom`` of the certified rightmost
root at the realised delays. A run that diverges is a result, not an error: the JSON says
``"status": "diverged"`` with the time and the signal, and the exit status is 0. Bad input (a
negative duration, an unknown scenario, a delay shorter than the inherent delay, a raw-form
problem) is one line on stderr and exit status 2, before any output file is written.
"""

from __future__ import annotations

from dataclasses import fields, replace

from ctcr.errors import InputError
from ctcr.roots import rightmost_roots
from ctcr.sampled import sampled_roots

from design.execution import budget
from design.grading.sampled import sampled_loop
from design.execution.atomic import write_text
from design.cli.common import add_gain_argument, emit_json, load, parse_floats, parse_points
from design.twin import SCENARIOS, TWIN_LABELS, simulate, twin_of, twin_settings

NAME = "simulate"
HELP = "sampled-data simulation of the plant's twin (tracking or impulse) at a delay point"


def add_arguments(p):
    p.add_argument("problem", help="problem file (TOML), or case_i / case_ii")
    p.add_argument(
        "--at",
        required=True,
        metavar="T1,T2",
        help="total delay of each feedback line (in the problem's time unit), at least the "
        "inherent delay, or the name of one of the problem's points (analysis.points; 'design' "
        "with --gain)",
    )
    add_gain_argument(p)
    p.add_argument(
        "--scenario",
        default="tracking",
        metavar="NAME",
        help="tracking (the problem's references; eq. 14 for the cart-pendulum) or "
        "impulse (tracking plus a pulse on an input)",
    )
    p.add_argument(
        "--duration",
        metavar="S",
        help="simulated time in the problem's time unit (default 10, or the problem's "
        "simulation.duration)",
    )
    p.add_argument(
        "--impulse",
        metavar="A,W,T",
        help="impulse amplitude (cart-pendulum: N m of "
        "cart-motor torque; other plants: units of the input), width and start "
        "time (in the problem's time unit)",
    )
    p.add_argument(
        "--impulse-input",
        metavar="NAME",
        help="the input the impulse acts on "
        "(linear twin; default the problem's simulation.impulse.input or the first)",
    )
    p.add_argument(
        "--no-friction", action="store_true", help="switch Coulomb friction off (cart-pendulum)"
    )
    p.add_argument("--no-quantisation", action="store_true", help="ideal encoders/quantisers")
    p.add_argument("--no-noise", action="store_true", help="no sensor noise (linear twin)")
    p.add_argument(
        "--bandwidth", metavar="HZ", help="bandwidth of the velocity differentiator (cart-pendulum)"
    )
    p.add_argument("--json", metavar="FILE", help="write the metrics as JSON ('-' for stdout)")
    p.add_argument("--csv", metavar="FILE", help="write the time series as CSV")
    p.add_argument("--png", metavar="FILE", help="draw the run (tracking or disturbance plot)")


def _impulse(args):
    if args.impulse is None and args.impulse_input is None:
        return None
    if args.scenario != "impulse":
        opt = "--impulse" if args.impulse is not None else "--impulse-input"
        raise InputError(opt, args.impulse or args.impulse_input, "only for --scenario impulse")
    out = {}
    if args.impulse is not None:
        a, w, t = parse_floats(args.impulse, "--impulse", 3)
        out = {"amplitude": a, "width": w, "time": t}
    return out


#: Command-line switches that set a setting of the twin: (flag, setting, how it is read).
_SWITCHES = (
    ("--no-friction", "friction", "off"),
    ("--no-quantisation", "quantisation", "off"),
    ("--no-noise", "noise", "off"),
    ("--bandwidth", "differentiator_bandwidth", "number"),
)


def _settings(args, prob, defaults):
    """The twin's settings with the command line's switches applied. A switch the plant's twin
    has no setting for (friction on the linear twin, noise on the cart-pendulum's) is refused
    naming the switch; "off" is False for a switch and an empty table for a per-state one."""
    settings = defaults.settings
    have = {f.name for f in fields(settings)}
    changes = {}
    for flag, name, kind in _SWITCHES:
        given = getattr(args, flag[2:].replace("-", "_"))
        if given is None or given is False:
            continue
        if name not in have:
            raise InputError(flag, given, f"the {TWIN_LABELS[twin_of(prob)]} has no {name} setting")
        if kind == "off":
            changes[name] = False if isinstance(getattr(settings, name), bool) else {}
        else:
            value = parse_floats(given, flag, 1)[0]
            if value <= 0:
                raise InputError(flag, given, "must be positive")
            changes[name] = value
    return replace(settings, **changes) if changes else settings


def run(args) -> int:
    if args.scenario not in SCENARIOS:
        raise InputError(
            "--scenario", args.scenario, f"unknown scenario; known: {', '.join(SCENARIOS)}"
        )
    duration = None
    if args.duration is not None:
        duration = parse_floats(args.duration, "--duration", 1)[0]
        if duration <= 0:
            raise InputError("--duration", args.duration, "must be positive")
    impulse = _impulse(args)
    prob = load(args.problem, args.gain)
    if prob.form != "feedback":
        raise InputError(
            "problem",
            args.problem,
            "simulate needs a feedback-form problem "
            "(plant, controller K and delay lines), not a raw delay system",
        )
    (tau,) = parse_points([args.at], prob.system.m, prob.points)
    tau = [float(t) for t in tau]
    defaults = twin_settings(prob)
    settings = _settings(args, prob, defaults)
    # the cart-pendulum's RK4 is checked against the plant's fastest mode; the linear twin is
    # discretised exactly (no substeps): only the size of the run counts
    budget.check_simulation(
        prob,
        duration or defaults.duration or 10.0,
        settings if hasattr(settings, "substeps") else None,
        budget.limits_from(args),
        "--duration" if duration else "simulation.duration",
    )
    if args.scenario == "impulse":
        impulse = (defaults.impulse or {}) | (impulse or {})
        if args.impulse_input is not None:
            impulse["input"] = args.impulse_input
    res = simulate(
        prob,
        at=tau,
        scenario=args.scenario,
        duration=duration,
        settings=settings,
        impulse=impulse,
        tau_field="--at",
    )
    data = res.to_dict()
    data["problem_file"] = prob.source
    if res.disturbance is not None:
        dom = rightmost_roots(prob.system, res.delays.realised)
        loop, _ = sampled_loop(prob, prob.K, tau)
        sampled = sampled_roots(loop)
        data["decay"] = {
            "rate_per_s": res.disturbance.decay_rate,
            "minus_re_sdom_per_s": -dom.dominant.real,
            "roots_status": dom.status,
            "sampled_rate_per_s": -sampled.decay_rate,
            "sampled_status": sampled.status.value,
            "note": "decay rate of the impulse response against -Re s_dom of the "
            "certified rightmost root at the realised delays, and against -ln(rho) / Ts of the "
            "sampled loop (the exact discrete-time closed loop with the hold, which the linear "
            "twin runs)",
        }
    # every output is computed before the first is written; each write is atomic
    if args.png:
        from reports.sim_figures import twin_figure  # lazy: matplotlib, for --png only

        twin_figure(res, args.png)
    if args.csv:
        write_text(args.csv, res.csv_text())
    if args.json or not (args.png or args.csv):
        emit_json(data, args.json, prob.units)
    if args.json not in (None, "-"):
        u = prob.units
        d = res.delays

        def shown(taus):  # ms for a problem in seconds, else its own time unit
            if u.seconds:
                return "(" + ", ".join(f"{t * 1e3:g}" for t in taus) + ") ms"
            return "(" + ", ".join(f"{t:.6g}" for t in taus) + f") {u.time}"

        note = f" (rounded to whole samples from {shown(d.requested)})" if d.rounded else ""
        extra = ""
        if "decay" in data and data["decay"]["rate_per_s"] is not None:
            extra = (
                f"; decay {data['decay']['rate_per_s']:.4g} {u.rate} "
                f"(sampled loop {data['decay']['sampled_rate_per_s']:.4g} {u.rate}, "
                f"-Re s_dom {data['decay']['minus_re_sdom_per_s']:.4g} {u.rate})"
            )
        print(f"{prob.title}: delays realised as {shown(d.realised)}{note}: {res.verdict}" + extra)
    return 0
