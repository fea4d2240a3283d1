"""Units: a problem in minutes is labelled in minutes everywhere, a problem in seconds as before.

The CSTR of ``problems/cstr_minutes.toml`` (time in minutes, T in K, c_A in mol/L) goes through
the commands a user runs -- ``report`` (HTML and PDF), ``design --json``, ``map``, ``simulate``
and ``whatif`` -- once, in one module fixture; every figure is inspected as matplotlib saves it
(its axis labels, titles, legends, colour bars and texts), the report's table headings and text
are read from the HTML and the PDF, and every JSON key of every output is walked. None may
carry a unit of seconds; the minute labels must be there. A problem in seconds keeps its labels
and JSON names, and the bad ``[units]`` tables are refused naming the key.
"""

from __future__ import annotations

import json
import re
from html import unescape
from pathlib import Path

import matplotlib.figure
import pypdfium2 as pdfium
import pytest

from ctcr.errors import InputError
from design.grading.grader import candidate_key
from problems import Problem, Units, load_problem, parse_problem
from problems.units import ANGULAR_KEYS, FREQUENCY_KEYS, RATE_KEYS, TIME_KEYS
from tests.conftest import run_cli
from tests.test_pdf_layout import assert_layout

ROOT = Path(__file__).resolve().parents[1]
CSTR = ROOT / "problems" / "cstr_minutes.toml"
SERVO = ROOT / "problems" / "dc_servo.toml"

#: A unit of seconds as a label: in brackets (not the plural "pocket(s)"), after a number, a
#: rate or frequency of seconds anywhere, or a square second.
SECONDS_LABEL = re.compile(
    r"""(?x)
    (?<![A-Za-z])\((?:s|s\^2|s\$\^2\$|s²|1/s|rad/s|Hz|ms)\)
    | \d\s*(?:s|s\^2|s\$\^2\$|s²|ms)(?![\w^²$])
    | (?<![\w/])(?:1/s|rad/s|Hz)(?![\w/])
    | (?<!\w)s(?:\^2|\$\^2\$|²)
    """
)
#: Wall-clock times are real seconds whatever the problem's unit (how long a step took).
WALL_CLOCK = re.compile(r"wall-clock time\s+[-+.\deE]+\s+s")
#: JSON keys named for seconds, and unit values of seconds.
SECONDS_KEY = re.compile(r"(_s|_per_s|_rad_s|_hz|_s2)$")
SECONDS_UNITS = {"s", "s^2", "1/s", "rad/s", "Hz"}


def seconds_labels(text: str) -> list[str]:
    """The labels of seconds in ``text``, wall-clock times left out."""
    return [m.group(0) for m in SECONDS_LABEL.finditer(WALL_CLOCK.sub("", text))]


def figure_texts(fig) -> list[str]:
    """Every text a reader sees on ``fig`` apart from tick numbers: axis labels, titles,
    legends (colour bars are axes with a label), annotations and the figure's title."""
    out = [fig._suptitle.get_text()] if fig._suptitle is not None else []
    for ax in fig.axes:
        out += [ax.get_xlabel(), ax.get_ylabel(), ax.get_title()]
        out += [t.get_text() for t in ax.texts]
        leg = ax.get_legend()
        if leg is not None:
            out += [t.get_text() for t in leg.get_texts()]
    for leg in fig.legends:
        out += [t.get_text() for t in leg.get_texts()]
    return [t for t in out if t]


def json_keys(data, keys=None, units=None) -> tuple[set, set]:
    """(every key, every value of a ``unit``/``measure_unit`` key) of plain data."""
    keys = set() if keys is None else keys
    units = set() if units is None else units
    if isinstance(data, dict):
        for k, v in data.items():
            keys.add(k)
            if k in ("unit", "measure_unit") and isinstance(v, str):
                units.add(v)
            json_keys(v, keys, units)
    elif isinstance(data, list):
        for v in data:
            json_keys(v, keys, units)
    return keys, units


@pytest.fixture
def saved_figures(monkeypatch):
    """{file name: [texts]} of every matplotlib figure saved while the fixture is active."""
    seen: dict = {}
    original = matplotlib.figure.Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        seen[Path(str(fname)).name] = figure_texts(self)
        return original(self, fname, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    return seen


@pytest.fixture(scope="module")
def cstr_run(tmp_path_factory):
    """The CSTR through report, design --json, map, simulate and whatif; every saved figure's
    texts."""
    mp = pytest.MonkeyPatch()
    seen: dict = {}
    original = matplotlib.figure.Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        # a temporary name (.map.png.tmp123.xyz.png) is keyed by the file it becomes
        seen[Path(str(fname)).name.lstrip(".").split(".tmp")[0]] = figure_texts(self)
        return original(self, fname, *args, **kwargs)

    mp.setattr(matplotlib.figure.Figure, "savefig", savefig)
    d = tmp_path_factory.mktemp("cstr")
    store = str(d / "store")
    runs = {}
    try:
        runs["report"] = run_cli(
            "report", str(CSTR), "--out", str(d / "rep"), "--grid", "10", "--quick",
            "--workers", "1", "--store", store,
        )  # fmt: skip
        runs["design"] = run_cli(
            "design", str(CSTR), "--json", str(d / "design.json"), "--workers", "1",
            "--store", store,
        )  # fmt: skip
        runs["map"] = run_cli(
            "map", str(CSTR), "--json", str(d / "map.json"), "--png", str(d / "map_cli.png")
        )
        runs["simulate"] = run_cli(
            "simulate", str(CSTR), "--at", "0.1,0.2", "--scenario", "impulse",
            "--json", str(d / "sim.json"), "--png", str(d / "sim.png"),
        )  # fmt: skip
        runs["whatif"] = run_cli(
            "whatif", str(CSTR), "--vary", "alpha=0.4:1.0:3", "--json", str(d / "whatif.json"),
            "--png", str(d / "whatif.png"), "--workers", "1", "--store", store,
        )  # fmt: skip
    finally:
        mp.undo()
    return d, runs, seen


@pytest.mark.slow
def test_the_commands_succeed(cstr_run):
    _, runs, _ = cstr_run
    for name, (code, out, err) in runs.items():
        assert code == 0, f"{name}: {err}"
    # the printed recommendation and summary lines speak minutes
    out = runs["design"][1]
    assert "Re s_dom (1/min)" in out and "delays (min)" in out, out
    assert not seconds_labels(out), seconds_labels(out)
    wi = runs["whatif"][1]
    assert "area (min^2)" in wi and "Re s_dom (1/min)" in wi and not seconds_labels(wi), wi
    sim = runs["simulate"][1]
    assert ") min" in sim and "1/min" in sim and not seconds_labels(sim), sim


@pytest.mark.slow
def test_every_figure_is_labelled_in_minutes(cstr_run):
    _, _, seen = cstr_run
    # the report's six figures and the two the commands drew
    for name in ("map.png", "dominant.png", "schedule.png", "design_alpha_scan.png"):
        assert name in seen, sorted(seen)
    assert {"tracking.png", "impulse.png", "map_cli.png", "sim.png", "whatif.png"} <= set(seen)
    for name, texts in seen.items():
        bad = [t for t in texts if seconds_labels(t)]
        assert not bad, f"{name}: {bad}"
    joined = {name: " | ".join(texts) for name, texts in seen.items()}
    for name in ("map.png", "schedule.png", "map_cli.png"):
        assert r"$\tau_{T}$ (min)" in joined[name] and r"$\tau_{c}$ (min)" in joined[name]
        assert "min$^2$" in joined[name]  # the stable area in the legend
    assert "(1/min)" in joined["dominant.png"]  # the colour bar
    assert "stable area (min$^2$)" in joined["design_alpha_scan.png"]
    for name in ("tracking.png", "impulse.png", "sim.png"):
        assert "time t (min)" in joined[name], joined[name]
        assert "(K)" in joined[name], joined[name]  # the temperature's unit on the state axis
    assert "stable-pocket area (min$^2$)" in joined["whatif.png"]
    assert "at scheduled point (1/min)" in joined["whatif.png"]
    assert "1/min" in joined["impulse.png"]  # the fitted decay in the legend
    assert "mol/L" in joined["impulse.png"]  # the response of both states, with their units


@pytest.mark.slow
def test_the_figures_state_the_numbers_the_json_holds(cstr_run):
    """Two outputs of one computation agree to the printed digits, under their minute names:
    the map's legend and its JSON area; the impulse figure's fitted decay of T and the
    simulation JSON's ``decay_rate_per_min``."""
    d, _, seen = cstr_run
    area = json.loads((d / "map.json").read_text())["stable_area"]
    legend = next(t for t in seen["map_cli.png"] if t.startswith("stable ("))
    assert f"area {area:.4g} min$^2$" in legend, legend
    rate = json.loads((d / "sim.json").read_text())["metrics"]["T"]["decay_rate_per_min"]
    assert rate is not None and rate > 0
    assert f"T (decay {rate:.3g} 1/min)" in seen["sim.png"], seen["sim.png"]


def _report_text(d: Path) -> tuple[str, list[str]]:
    html = (d / "rep" / "report.html").read_text(encoding="utf-8")
    body = re.sub(r"<style>.*?</style>", "", html, flags=re.S)
    body = re.sub(r'src="data:[^"]*"', "", body)
    heads = [re.sub(r"<[^>]+>", "", h).strip() for h in re.findall(r"<th>(.*?)</th>", body)]
    text = unescape(re.sub(r"<[^>]+>", " ", body))
    return text, [unescape(h) for h in heads]


@pytest.mark.slow
def test_report_tables_and_text_are_in_minutes(cstr_run):
    d, _, _ = cstr_run
    text, heads = _report_text(d)
    assert not [h for h in heads if seconds_labels(h)], [h for h in heads if seconds_labels(h)]
    assert not seconds_labels(text), seconds_labels(text)
    for label in ("delays (min)", "Re s_dom (1/min)", "time constant (min)", "box (min)"):
        assert label in heads, (label, heads)
    assert "stable area (min²)" in heads
    assert "Units: time in min" in text and "T in K" in text and "c_A in mol/L" in text
    # the PDF is made from the same HTML: its text read back says minutes too
    pdf = pdfium.PdfDocument(str(d / "rep" / "report.pdf"))
    pages = "\n".join(pdf[i].get_textpage().get_text_range() for i in range(len(pdf)))
    pdf.close()
    assert "1/min" in pages and "(min)" in pages
    assert not seconds_labels(pages), seconds_labels(pages)
    assert_layout(d / "rep" / "report.pdf", d / "rep" / "report.html")


@pytest.mark.slow
def test_rms_and_impulse_tables_carry_the_problems_units(cstr_run):
    d, _, _ = cstr_run
    result = json.loads((d / "rep" / "result.json").read_text())
    sims = {s["kind"]: s for s in result["simulations"]}
    rms = {m["name"]: m["unit"] for m in sims["tracking"]["metrics"]}
    assert rms == {"RMS T error": "K"}
    units = {m["name"]: m["unit"] for m in sims["disturbance"]["metrics"]}
    assert units["-Re s_dom at the point (rightmost root)"] == "1/min"
    assert set(units.values()) <= {"1/min", "min"}
    assert result["problem"]["units"] == {
        "time": "min",
        "states": {"T": "K", "c_A": "mol/L"},
        "inputs": {"Tc": "K"},
    }


@pytest.mark.slow
def test_no_json_key_or_unit_is_named_for_seconds(cstr_run):
    d, _, _ = cstr_run
    files = {
        "result.json": d / "rep" / "result.json",
        "design.json": d / "design.json",
        "map.json": d / "map.json",
        "sim.json": d / "sim.json",
        "whatif.json": d / "whatif.json",
    }
    for name, path in files.items():
        keys, units = json_keys(json.loads(path.read_text()))
        assert not {k for k in keys if SECONDS_KEY.search(k)}, (name, sorted(keys))
        assert not units & SECONDS_UNITS, (name, units)
    sim = json.loads(files["sim.json"].read_text())
    # the renamed fields hold the run's own numbers (the problem's, in minutes: no conversion)
    assert sim["duration_min"] == 20.0
    assert sim["delays"]["sample_period_min"] == 0.025
    assert sim["delays"]["realised_min"] == pytest.approx([0.1, 0.2], abs=1e-12)
    assert sim["disturbance"]["impulse_width_min"] == pytest.approx(0.5)
    decay = sim["decay"]
    assert decay["rate_per_min"] > 0 and decay["minus_re_sdom_per_min"] > 0
    design = json.loads(files["design.json"].read_text())
    assert design["recommendation"]["headline"].count(" min") >= 2
    assert "1/min" in design["recommendation"]["headline"]


def test_a_seconds_problem_keeps_its_labels_and_json_names(tmp_path, saved_figures):
    """dc_servo (seconds): the JSON fields keep their _s names, the axes say s and ms."""
    out = tmp_path / "sim.json"
    code, stdout, err = run_cli(
        "simulate", str(SERVO), "--at", "0.002", "--scenario", "impulse",
        "--json", str(out), "--png", str(tmp_path / "sim.png"),
    )  # fmt: skip
    assert code == 0, err
    d = json.loads(out.read_text())
    for key in ("duration_s", "diverged_at_s"):
        assert key in d
    assert "sample_period_s" in d["delays"] and "settling_time_s" in d["disturbance"]
    assert "rate_per_s" in d["decay"]
    assert ") ms" in stdout  # delays of a problem in seconds are shown in ms, as before
    texts = " | ".join(next(iter(saved_figures.values())))
    assert "time t (s)" in texts and "ms" in texts
    p = load_problem(SERVO)
    assert p.units == Units() and "units" not in p.to_dict()
    assert p.units.relabel(d) is d  # seconds: the identity, not even a copy


def test_units_labels_and_keys():
    u = Units(time="min", states=(("T", "K"),))
    assert (u.area, u.rate, u.angular, u.frequency) == ("min^2", "1/min", "rad/min", "cycles/min")
    assert Units().frequency == "Hz"
    assert u.key("time_constant_s") == "time_constant_min"
    assert u.key("decay_rate_per_s") == "decay_rate_per_min"
    assert u.key("frequency_rad_s") == "frequency_rad_per_min"
    assert u.key("frequency_hz") == "frequency_cycles_per_min"
    assert u.key("seconds") == "seconds"  # wall-clock time stays in seconds
    data = {"T_s": 1.0, "rms": {"T_s": 2.0}, "window_s": [0, 1], "unit": "1/s"}
    assert u.relabel(data) == {
        "T_s": 1.0,  # a name that is not a unit field (a state called T_s) is kept
        "rms": {"T_s": 2.0},
        "window_min": [0, 1],
        "unit": "1/min",
    }
    assert data["window_s"] == [0, 1]  # the input is left as it was
    assert Units.from_dict(u.to_dict()) == u


def test_every_json_field_named_for_seconds_is_renamed():
    """Every field name spelt for seconds in the code is one :meth:`Units.relabel` renames, so a
    new field cannot keep "_s" in a problem in minutes unnoticed."""
    known = TIME_KEYS | RATE_KEYS | ANGULAR_KEYS | FREQUENCY_KEYS
    found = set()
    for pkg in ("design", "ctcr", "problems", "reports"):
        for path in (ROOT / pkg).rglob("*.py"):
            text = path.read_text(encoding="utf-8")
            found |= set(re.findall(r"""["']([a-z][a-z0-9_]*(?:_s|_per_s|_rad_s|_hz))["']""", text))
    assert found, "the scan found no field at all"
    assert found <= known, sorted(found - known)


CSTR_TEXT = CSTR.read_text(encoding="utf-8")
UNITS_TABLE = """[units]
time = "min"
states = { T = "K", c_A = "mol/L" }
inputs = { Tc = "K" }
"""


@pytest.mark.parametrize(
    "table, field",
    [
        ('[units]\ntime = "min"\nstates = { Tx = "K" }\n', "units.states.Tx"),
        ('[units]\ntime = "min"\nstates = { T = 1 }\n', "units.states.T"),
        ('[units]\ntime = ""\n', "units.time"),
        ("[units]\ntime = 60\n", "units.time"),
        ('[units]\ntime = "1/min"\n', "units.time"),
        ('[units]\ninputs = { q = "L/min" }\n', "units.inputs.q"),
        ('[units]\ninputs = { Tc = "" }\n', "units.inputs.Tc"),
        ('[units]\nspam = "min"\n', "units.spam"),
        ('[units]\nstates = ["K"]\n', "units.states"),
        ('units = "min"\n', "units"),
    ],
)
def test_bad_units_are_refused_naming_the_key(table, field, tmp_path):
    assert UNITS_TABLE in CSTR_TEXT
    text = CSTR_TEXT.replace(UNITS_TABLE, "")
    text = table + text if not table.startswith("[") else text + "\n" + table
    with pytest.raises(InputError) as exc:
        parse_problem(text, "cstr")
    assert exc.value.field == field, str(exc.value)
    # and the command line says it in one line, exit 2
    p = tmp_path / "bad.toml"
    p.write_text(text, encoding="utf-8")
    code, _, err = run_cli("stability", str(p), "--at", "0.1,0.2")
    assert code == 2 and field in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err


def test_from_arrays_takes_units():
    p = Problem.from_arrays(
        [[4.379, 209.2], [-0.03571, -2.0]],
        [[2.092], [0.0]],
        [[3.75, 77.0]],
        lines=[[0], [1]],
        box=[[0, 0.3], [0, 1.5]],
        sample_period=0.025,
        state_names=["T", "c_A"],
        units={"time": "min", "states": {"T": "K"}},
    )
    assert p.units.time == "min" and p.units.state("T") == "K" and p.units.state("c_A") == ""
    assert p.to_dict()["units"]["time"] == "min"
    with pytest.raises(InputError) as exc:
        Problem.from_arrays(
            [[0.0]], [[1.0]], [[1.0]], lines=[[0]], box=[[0, 1]], units={"states": {"y": "m"}}
        )
    assert exc.value.field == "units.states.y"
    # the sample-period check speaks the problem's unit
    with pytest.raises(InputError, match=r"\(1 min\)"):
        Problem.from_arrays(
            [[0.0]], [[1.0]], [[1.0]], lines=[[0]], box=[[0, 1]], sample_period=2.0,
            units={"time": "min"},
        )  # fmt: skip


def test_the_cart_pendulum_model_is_in_seconds():
    text = (ROOT / "problems" / "case_i.toml").read_text(encoding="utf-8")
    with pytest.raises(InputError) as exc:
        parse_problem(text + '\n[units]\ntime = "min"\n', "case_i")
    assert exc.value.field == "units.time"


def test_a_grade_in_minutes_is_stored_apart_from_one_in_seconds():
    """The same numbers in minutes and in seconds are graded apart (a grade's texts name its
    unit), and a problem that says seconds keys its grades as one that says nothing."""
    args = dict(lines=[[0]], box=[[0, 1]], inherent=[0.1], sample_period=0.05)
    K = [[1.0]]
    plain = Problem.from_arrays([[0.0]], [[1.0]], K, **args)
    secs = Problem.from_arrays([[0.0]], [[1.0]], K, units={"time": "s"}, **args)
    mins = Problem.from_arrays([[0.0]], [[1.0]], K, units={"time": "min"}, **args)
    assert candidate_key(plain, K, {}) == candidate_key(secs, K, {})
    assert candidate_key(mins, K, {}) != candidate_key(plain, K, {})
