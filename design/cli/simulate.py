"""``delaysched simulate``: a sampled-data run of the plant's twin at one delay point.

The cart-pendulum runs on its nonlinear twin (the paper's rig, section V); every other
feedback-form plant on the linear twin (:mod:`design.twin.linear`). The impulse scenario reports
the decay rate of the response beside ``-Re s_dom`` of the certified rightmost root at the
realised delays. A run that diverges is a result, not an error: the JSON says
``"status": "diverged"`` with the time and the signal, and the exit status is 0. Bad input (a
negative duration, an unknown scenario, a delay shorter than the inherent delay, a raw-form
problem) is one line on stderr and exit status 2, before any output file is written.
"""

from __future__ import annotations

from ctcr.errors import InputError

from design.execution import budget
from design.cli.common import emit_json, load, parse_floats

NAME = "simulate"
HELP = "sampled-data simulation of the plant's twin (tracking or impulse) at a delay point"


def add_arguments(p):
    p.add_argument("problem", help="problem file (TOML), or case_i / case_ii")
    p.add_argument(
        "--at",
        required=True,
        metavar="T1,T2",
        help="total delay of each feedback line (s), at least the inherent delay",
    )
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
        help="simulated time in s (default 10, or the problem's simulation.duration)",
    )
    p.add_argument(
        "--impulse",
        metavar="A,W,T",
        help="impulse amplitude (cart-pendulum: N m of "
        "cart-motor torque; other plants: units of the input), width (s) and start "
        "time (s)",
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


def _run_cart(args, prob, tau, duration, impulse):
    from design.twin.cart_pendulum import settings_from_problem, simulate

    if args.impulse_input is not None:
        raise InputError(
            "--impulse-input",
            args.impulse_input,
            "the cart-pendulum's impulse acts on the cart motor",
        )
    if args.no_noise:
        raise InputError("--no-noise", True, "the cart-pendulum twin has no sensor noise")
    overrides = {}
    if args.no_friction:
        overrides["friction"] = False
    if args.no_quantisation:
        overrides["quantisation"] = False
    if args.bandwidth is not None:
        bw = parse_floats(args.bandwidth, "--bandwidth", 1)[0]
        if bw <= 0:
            raise InputError("--bandwidth", args.bandwidth, "must be positive")
        overrides["differentiator_bandwidth"] = bw
    settings, file_duration, _ = settings_from_problem(prob, **overrides)
    budget.check_simulation(
        prob,
        duration or file_duration or 10.0,
        settings,
        budget.limits_from(args),
        "--duration" if duration else "simulation.duration",
    )
    return simulate(
        prob, tau, args.scenario, duration, settings=settings, impulse=impulse, tau_field="--at"
    )


def _run_linear(args, prob, tau, duration, impulse):
    from dataclasses import replace

    from design.twin.linear import simulate_linear
    from design.twin.linear_settings import linear_settings_from_problem

    for opt, given in (("--no-friction", args.no_friction), ("--bandwidth", args.bandwidth)):
        if given:
            raise InputError(opt, given, "only for the cart-pendulum's nonlinear twin")
    settings, file_duration, file_imp, _ = linear_settings_from_problem(prob)
    # exact zero-order-hold discretisation: no integrator limit, only the run's size
    budget.check_simulation(
        prob,
        duration or file_duration or 10.0,
        None,
        budget.limits_from(args),
        "--duration" if duration else "simulation.duration",
    )
    if args.no_quantisation:
        settings = replace(settings, quantisation={})
    if args.no_noise:
        settings = replace(settings, noise={})
    if args.scenario == "impulse":
        base = (
            {}
            if file_imp is None
            else {
                "input": file_imp.input,
                "amplitude": file_imp.amplitude,
                "width": file_imp.width,
                "time": file_imp.time,
            }
        )
        impulse = base | (impulse or {})
        if args.impulse_input is not None:
            impulse["input"] = args.impulse_input
    return simulate_linear(
        prob, tau, args.scenario, duration, settings=settings, impulse=impulse, tau_field="--at"
    )


def run(args) -> int:
    from design.execution.atomic import write_text
    from design.twin.scenarios import SCENARIOS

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
    prob = load(args.problem)
    if prob.form != "feedback":
        raise InputError(
            "problem",
            args.problem,
            "simulate needs a feedback-form problem "
            "(plant, controller K and delay lines), not a raw delay system",
        )
    tau = parse_floats(args.at, "--at", prob.system.m)
    cart = prob.model == "cart_pendulum"
    res = (_run_cart if cart else _run_linear)(args, prob, tau, duration, impulse)
    data = res.to_dict()
    data["problem_file"] = prob.source
    if res.disturbance is not None:
        from ctcr.roots import rightmost_roots

        dom = rightmost_roots(prob.system, res.delays.realised)
        data["decay"] = {
            "rate_per_s": res.disturbance.decay_rate,
            "minus_re_sdom_per_s": -dom.dominant.real,
            "roots_status": dom.status,
            "note": "decay rate of the impulse response against -Re s_dom of the "
            "certified rightmost root at the realised delays",
        }
    # every output is computed before the first is written; each write is atomic
    if args.png:
        if cart:
            from reports.sim_figures import disturbance_figure, tracking_figure

            if res.response is not None:
                disturbance_figure([res], args.png, labels=[prob.title])
            else:
                tracking_figure([res], args.png, labels=[prob.title])
        else:
            from reports.sim_figures import twin_figure

            twin_figure(res, args.png)
    if args.csv:
        write_text(args.csv, res.csv_text())
    if args.json or not (args.png or args.csv):
        emit_json(data, args.json)
    if args.json not in (None, "-"):
        d = res.delays
        note = ""
        if d.rounded:
            note = (
                " (rounded to whole samples from "
                + ", ".join(f"{t * 1e3:g}" for t in d.requested)
                + " ms)"
            )
        extra = ""
        if "decay" in data and data["decay"]["rate_per_s"] is not None:
            extra = (
                f"; decay {data['decay']['rate_per_s']:.4g} 1/s "
                f"(-Re s_dom {data['decay']['minus_re_sdom_per_s']:.4g} 1/s)"
            )
        print(
            f"{prob.title}: delays realised as ("
            + ", ".join(f"{t * 1e3:g}" for t in d.realised)
            + f") ms{note}: {res.verdict}"
            + extra
        )
    return 0
