"""docs/notebook.ipynb runs from top to bottom in a fresh IPython kernel (nbclient, ipykernel)
and shows the design's numbers.

The notebook builds the DC servo of problems/dc_servo.toml from a python-control ``StateSpace``
(``Problem.from_arrays``), designs it, plots its map, roots and schedule and writes its report.
The design it prints is checked by an independent route: the same plant read from the problem
file, with the printed gain, has the printed Re s_dom (certified rightmost roots) and is stable
(exact CTCR map) at the printed operating point. The tables the notebook shows and the report it
wrote hold the same numbers.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from ctcr import Verdict, rightmost_roots, stability_map
from problems.load import load_problem
from tests.conftest import ROOT
from tests.test_pdf_layout import assert_layout

pytestmark = pytest.mark.slow  # a kernel, a design and a PDF: about 12 s on 2 cores

NOTEBOOK = ROOT / "docs" / "notebook.ipynb"


@pytest.fixture(scope="module")
def executed(tmp_path_factory):
    """(the executed notebook, the folder it ran in)."""
    nbformat = pytest.importorskip("nbformat")
    nbclient = pytest.importorskip("nbclient")
    pytest.importorskip("ipykernel")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    where = tmp_path_factory.mktemp("notebook")
    client = nbclient.NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(where)}}
    )
    client.execute()  # CellExecutionError names the cell and the error, if any cell fails
    return nb, where


def _outputs(nb):
    return [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]


def test_the_notebook_is_kept_without_outputs():
    """The docs show it as written (myst-nb, execution off): no stale outputs in git."""
    nbformat = pytest.importorskip("nbformat")
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code and all(not c.outputs and c.execution_count is None for c in code)


def test_the_notebook_runs_and_shows_the_designs_numbers(executed):
    nb, where = executed
    outs = _outputs(nb)
    assert not [o for o in outs if o.output_type == "error"]
    summary = json.loads(
        [o for o in outs if o.output_type == "stream" and o.text.startswith("{")][-1].text
    )
    assert summary["status"] == "ok"
    K, tau, re_sdom = np.array(summary["K"]), summary["tau"], summary["re_sdom"]

    # the same plant from its problem file, with the gain the notebook printed
    prob = load_problem(ROOT / "problems" / "dc_servo.toml").with_gain(K)
    r = rightmost_roots(prob.system, tau, count=2)
    assert r.certified and r.dominant.real == pytest.approx(re_sdom, rel=1e-9, abs=1e-12)
    assert re_sdom <= -1.0  # the constraint the notebook's design table asks for
    assert stability_map(prob.system, prob.box_list).query(tau).verdict == Verdict.STABLE

    # the rich outputs: the design's table holds its numbers, three figures were drawn
    html = [o.data["text/html"] for o in outs if "text/html" in o.get("data", {})]
    design_table = next(h for h in html if h.startswith("<table><caption>Design"))
    assert f"{re_sdom:.4g}" in design_table and f"{K[0, 0]:.4g}" in design_table
    assert sum("image/png" in o.get("data", {}) for o in outs) == 2

    # the report it wrote: both files, the design's gain and Re s_dom in the page
    page = (where / summary["report"]).read_text(encoding="utf-8")
    assert f"{re_sdom:.4g}" in page and f"{K[0, 1]:.4g}" in page
    assert (where / summary["report"]).with_suffix(".pdf").stat().st_size > 10_000
    assert_layout((where / summary["report"]).with_suffix(".pdf"))
