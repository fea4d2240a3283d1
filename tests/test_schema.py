"""One schema for the problem file: every key of every table checked when the file loads."""

from __future__ import annotations

from dataclasses import fields

import pytest

from ctcr.errors import InputError
from design.twin.linear_settings import LinearTwinSettings
from design.twin.settings import TwinSettings
from problems.load import BUILTIN, parse_problem
from problems.schema import SIMULATION_KEYS
from tests.conftest import ROOT, run_cli


def test_schema_equals_the_twins_settings_fields():
    assert SIMULATION_KEYS["cart_pendulum"] == {f.name for f in fields(TwinSettings)} | {
        "duration",
        "impulse",
    }
    assert SIMULATION_KEYS["linear"] == {f.name for f in fields(LinearTwinSettings)} | {
        "duration",
        "impulse",
        "reference",
    }


CASE_II = BUILTIN["case_ii"].read_text()
TWO_MASS = (ROOT / "problems" / "two_mass_spring.toml").read_text()


@pytest.mark.parametrize(
    "text, field",
    [
        (CASE_II + "\n[simulation]\nfrictoin = false\n", "simulation.frictoin"),
        (CASE_II + '\n[design]\nnominal = { method = "lqr", QQ = 1 }\n', "design.nominal.QQ"),
        (
            CASE_II + '\n[design]\nsearch = { kind = "alpha", alpha_grd = 3 }\n',
            "design.search.alpha_grd",
        ),
        (CASE_II + "\n[design]\nschedul = { margin_samples = 2 }\n", "design.schedul"),
        (
            CASE_II + "\n[simulation]\nimpulse = { amplitude = 1.0, widht = 0.01 }\n",
            "simulation.impulse.widht",
        ),
        (CASE_II + "\n[simulation]\nreference = { x = [0.1, 0.4] }\n", "simulation.reference"),
        (TWO_MASS.replace("[simulation]", "[simulation]\nsubsteps = 4", 1), "simulation.substeps"),
    ],
)
def test_unknown_keys_are_refused_at_load(text, field):
    with pytest.raises(InputError) as e:
        parse_problem(text, "p.toml")
    assert e.value.field == field


def test_the_command_line_refuses_at_load_with_one_line(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text(CASE_II + "\n[simulation]\nfrictoin = false\n")
    for argv in (("map", str(f)), ("stability", str(f), "--at", "0.02,0.01")):
        code, out, err = run_cli(*argv)
        assert code == 2 and err.count("\n") == 1 and "simulation.frictoin" in err and out == ""


def test_every_shipped_problem_file_loads():
    from problems.load import load_problem

    for path in sorted((ROOT / "problems").glob("*.toml")):
        load_problem(path)
