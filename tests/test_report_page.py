"""The HTML report as a web page, driven in the system's Chromium by Playwright.

A small report is rendered from real results: a two-state plant with two delays, its exact map,
a 9 x 7 dominant-root grid (:func:`ctcr.dominant_map`, about 0.3 s) and three candidates (the
gain scaled by alpha, each with its own map). The page is opened in headless Chromium
(``/usr/bin/chromium``, no browser download: Playwright drives the system's build) and used as
a person would: a click on a heading of the candidates table re-orders its rows, and the pointer
over a cell of the grid reads out that cell's delays, unstable-root count and Re s_dom, checked
against the grid computed here. The page's Content-Security-Policy lets only the package's own
script run: a script added to the page is refused. The PDF of the same report shows none of it.
"""

from __future__ import annotations

import os
import re
import shutil

import numpy as np
import pytest

from ctcr import DelaySystem, dominant_map, stability_map
from ctcr.serialize import map_to_dict
from reports.figures import stability_map_figure
from reports.render import ReportError, render_html, write_report
from tests.test_pdf_layout import assert_layout

pytestmark = pytest.mark.slow  # about 6 s in all: Playwright's driver and Chromium start once

CHROMIUM = shutil.which("chromium") or (
    "/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None
)
A0 = np.array([[0.0, 1.0], [-1.0, -0.5]])
A1 = np.array([[0.0, 0.0], [-0.6, 0.0]])
A2 = np.array([[0.0, 0.0], [0.0, -0.8]])
BOX = [[0.0, 4.0], [0.0, 4.0]]
EVIL = "<script>document.title = 'ran'</script>"
# the read-out prints 4 significant digits (JavaScript's toPrecision(4))
DIGITS = 5e-4


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """(result, DominantMap, out folder): the report written as HTML and PDF."""
    figs = tmp_path_factory.mktemp("figs")
    out = tmp_path_factory.mktemp("page") / "out"
    cands = []
    for a in (1.0, 0.6, 0.8):
        m = stability_map(DelaySystem(A0, [a * A1, a * A2]), BOX)
        cands.append(
            {
                "name": f"alpha={a:g}",
                "alpha": a,
                "pockets": len(m.pockets),
                "stable_area": m.stable_area,
                "chosen": a == 1.0,
            }
        )
    s = DelaySystem(A0, [A1, A2])
    m = stability_map(s, BOX)
    dm = dominant_map(s, np.linspace(0.0, 4.0, 9), np.linspace(0.0, 4.0, 7), stability=m)
    stability_map_figure(m, figs / "map.png", title="the gain")
    plain = dm.to_dict()
    result = {
        "problem": {"title": f"Tiny {EVIL} plant", "box": BOX},
        "design": {"method": "Scale the gain by alpha.", "candidates": cands, "chosen": "alpha=1"},
        "cases": {
            "c": {
                "title": f"the gain {EVIL}",
                "map": map_to_dict(m),
                "figures": {"map": "map.png"},
                "dominant": {
                    "method": "continued over the grid, checked against CTCR",
                    "grid": {
                        k: plain[k] for k in ("tau1", "tau2", "real", "unstable_roots", "boundary")
                    },
                },
            }
        },
    }
    write_report(result, out, {"map.png": figs / "map.png"})
    return result, dm, out


@pytest.fixture(scope="module")
def browser():
    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (Debian: apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield b
        b.close()


def _open(browser, path):
    """A new page on ``path``: (page, console messages and page errors)."""
    page = browser.new_page(viewport={"width": 1100, "height": 900})
    said = []
    page.on("console", lambda m: said.append(f"{m.type}: {m.text}"))
    page.on("pageerror", lambda e: said.append(f"pageerror: {e}"))
    requests = []
    page.on("request", lambda r: requests.append(r.url))
    page.goto(path.resolve().as_uri())
    return page, said, requests


def test_click_on_a_heading_sorts_the_candidates(report, browser):
    result, _, out = report
    page, said, requests = _open(browser, out / "report.html")
    assert said == [] and requests == [(out / "report.html").resolve().as_uri()]
    rows = page.locator("table.candidates tbody tr")
    names = lambda: [t.split(" (")[0] for t in rows.locator("td:first-child").all_inner_texts()]  # noqa: E731
    cands = result["design"]["candidates"]
    assert names() == [c["name"] for c in cands]  # as the input lists them
    head = page.locator("table.candidates thead th", has_text="stable area")
    head.click()
    by_area = [c["name"] for c in sorted(cands, key=lambda c: c["stable_area"])]
    assert names() == by_area and by_area != [c["name"] for c in cands]
    assert head.get_attribute("aria-sort") == "ascending"
    head.click()
    assert names() == by_area[::-1] and head.get_attribute("aria-sort") == "descending"
    # the numbers moved with their rows: each row's area is still its candidate's
    area = dict(zip(names(), (float(x) for x in rows.locator("td:nth-child(4)").all_inner_texts())))
    for c in cands:
        assert area[c["name"]] == pytest.approx(c["stable_area"], rel=DIGITS)
    # the navigation bar stays in view at the end of the page, and its links lead to sections
    nav = page.locator("nav.sitenav")
    page.evaluate("window.scrollTo(0, document.body.scrollHeight)")
    assert page.evaluate("window.scrollY") > 500
    assert nav.bounding_box()["y"] == pytest.approx(0.0, abs=1.0) and nav.is_visible()
    ids = nav.locator("a").evaluate_all("as => as.map(a => a.getAttribute('href').slice(1))")
    assert "design" in ids and all(page.locator(f"[id='{i}']").count() == 1 for i in ids)
    page.close()


def _readout(text: str) -> tuple:
    """(tau1, tau2, unstable roots, Re s_dom) of the read-out's text."""
    m = re.fullmatch(
        r"tau1 = (\S+) s, tau2 = (\S+) s: (\d+) unstable roots?, Re s_dom = (\S+) 1/s"
        r"( \(on a stability boundary\))?",
        text.strip(),
    )
    assert m, text
    return float(m[1]), float(m[2]), int(m[3]), float(m[4])


def test_pointer_over_the_grid_reads_out_the_cell(report, browser):
    _, dm, out = report
    page, said, _ = _open(browser, out / "report.html")
    box = page.locator("div.explore")
    assert "ready" in box.get_attribute("class")  # the script ran under the page's CSP
    canvas = box.locator("canvas")
    canvas.scroll_into_view_if_needed()
    bb = canvas.bounding_box()
    inner = canvas.evaluate("c => [c.clientLeft, c.clientTop, c.clientWidth, c.clientHeight]")
    x0, y0 = bb["x"] + inner[0], bb["y"] + inner[1]
    n1, n2 = dm.tau1.size, dm.tau2.size
    # one stable and one unstable cell, off the boundary (both kinds exist on this grid)
    counts = np.where(dm.boundary, -1, dm.unstable_roots)
    cells = [tuple(np.argwhere(counts == 0)[0]), tuple(np.argwhere(counts > 0)[-1])]
    for i, j in cells:
        page.mouse.move(x0 + (i + 0.5) * inner[2] / n1, y0 + (n2 - j - 0.5) * inner[3] / n2)
        t1, t2, n, re_ = _readout(box.locator("output").inner_text())
        assert t1 == pytest.approx(dm.tau1[i], rel=DIGITS, abs=1e-12)
        assert t2 == pytest.approx(dm.tau2[j], rel=DIGITS, abs=1e-12)
        assert n == dm.unstable_roots[i, j]
        assert re_ == pytest.approx(dm.real[i, j], rel=DIGITS)
        # the CTCR count and the sign of Re s_dom tell the same story
        assert (n > 0) == (re_ > 0)
    page.mouse.move(1, 1)  # off the grid: the read-out goes back to its hint
    assert "Point at the grid" in box.locator("output").inner_text()
    assert said == []
    page.close()


def test_only_the_packages_own_script_runs(report, browser, tmp_path):
    _, _, out = report
    html = (out / "report.html").read_text(encoding="utf-8")
    assert "'unsafe-inline'" not in html and "<script>document.title" not in html
    page, said, _ = _open(browser, out / "report.html")
    title = page.title()
    assert "<script>" in title  # the problem's title is text
    page.close()
    # a script slipped into the page is refused by the policy; the package's still runs
    bad = tmp_path / "bad.html"
    bad.write_text(html.replace("<body>", f"<body>{EVIL}", 1), encoding="utf-8")
    page, said, _ = _open(browser, bad)
    assert page.title() == title
    assert any("Content Security Policy" in s for s in said), said
    assert "ready" in page.locator("div.explore").get_attribute("class")
    page.close()


def test_pdf_has_no_navigation_bar_nor_read_out(report):
    import pypdfium2 as pdfium

    _, _, out = report
    pdf = pdfium.PdfDocument(str(out / "report.pdf"))
    text = " ".join(pdf[k].get_textpage().get_text_range() for k in range(len(pdf)))
    assert "Point at the grid" not in text and "Explore the grid" not in text
    assert "Top " not in text.split("Contents")[0]  # the bar's first link
    assert_layout(out / "report.pdf")


def test_a_bad_grid_is_refused_naming_the_field(report, tmp_path):
    result, _, _ = report
    grid = dict(result["cases"]["c"]["dominant"]["grid"])
    grid["real"] = grid["real"][:-1]
    bad = {**result, "cases": {"c": {"title": "short grid", "dominant": {"grid": grid}}}}
    with pytest.raises(ReportError, match=r"^result\.cases\.c\.dominant\.grid\.real: must be 9"):
        render_html(bad, out_dir=tmp_path)


def test_one_delay_grid_reads_out_along_the_axis(browser, tmp_path):
    """A one-delay grid (Re s_dom of certified roots along tau, CTCR counts of the exact map) of
    a problem whose time is in minutes: the pointer over a cell reads out that delay (min), its
    count and Re s_dom (1/min)."""
    from ctcr import rightmost_roots
    from ctcr.single import single_delay_map

    s = DelaySystem(np.array([[0.0, 1.0], [0.0, -10.0]]), [np.array([[0, 0], [-200.0, -10.0]])])
    m = single_delay_map(s.A0, s.A[0], 0.0, 0.2)
    tau = np.linspace(0.0, 0.2, 9)
    real = [rightmost_roots(s, [t], count=2).dominant.real for t in tau]
    counts = [m.query([t]).unstable_roots for t in tau]
    assert 0 in counts and max(counts) > 0  # both sides of the crossing on the grid
    grid = {"tau": tau.tolist(), "real": real, "unstable_roots": counts}
    result = {
        "problem": {
            "title": "servo",
            "box": [[0.0, 0.2]],
            "lines": {"groups": [[0, 1]], "names": ["tau_net"]},
            "units": {"time": "min"},
        },
        "cases": {"s": {"title": "servo", "dominant": {"method": "roots", "grid": grid}}},
    }
    html, _ = render_html(result, out_dir=tmp_path)
    (tmp_path / "one.html").write_text(html, encoding="utf-8")
    page, said, _ = _open(browser, tmp_path / "one.html")
    canvas = page.locator("div.explore canvas")
    canvas.scroll_into_view_if_needed()
    bb = canvas.bounding_box()
    for i in (0, len(tau) - 1):
        page.mouse.move(bb["x"] + (i + 0.5) * bb["width"] / len(tau), bb["y"] + bb["height"] / 2)
        text = page.locator("div.explore output").inner_text()
        m_ = re.fullmatch(
            r"tau_net = (\S+) min: (\d+) unstable roots?, Re s_dom = (\S+) 1/min", text
        )
        assert m_, text
        assert float(m_[1]) == pytest.approx(tau[i], rel=DIGITS, abs=1e-12)
        assert int(m_[2]) == counts[i] and float(m_[3]) == pytest.approx(real[i], rel=DIGITS)
    assert said == []
    page.close()


def test_readout_grid_keeps_the_maps_own_points(report, monkeypatch):
    """The jobs' grid entry (design.jobs.stages.readout_grid): every k-th point of a finer
    grid with the last kept, each value the map's own at that point (6 digits), and the result
    accepted by the report."""
    from design.jobs import stages

    _, dm, _ = report
    full = stages.readout_grid(dm)
    assert full["tau1"] == dm.tau1.tolist() and full["unstable_roots"] == dm.unstable_roots.tolist()
    assert np.allclose(
        np.array(full["real"], float), dm.real, rtol=5e-6, atol=0
    )  # 6 significant digits
    monkeypatch.setattr(stages, "READOUT_POINTS", 4)
    g = stages.readout_grid(dm)
    i = [int(np.flatnonzero(dm.tau1 == t)[0]) for t in g["tau1"]]
    j = [int(np.flatnonzero(dm.tau2 == t)[0]) for t in g["tau2"]]
    assert len(i) <= 4 and len(j) <= 4 and i[0] == j[0] == 0
    assert i[-1] == dm.tau1.size - 1 and j[-1] == dm.tau2.size - 1
    assert np.allclose(
        np.array(g["real"], float), dm.real[np.ix_(i, j)], rtol=5e-6, atol=0
    )  # 6 significant digits
    assert g["boundary"] == dm.boundary[np.ix_(i, j)].tolist()
    from reports.interactive import grid_payload

    p = grid_payload(g, "grid", ["tau1", "tau2"], "t")
    assert p["unstable"] == dm.unstable_roots[np.ix_(i, j)].tolist()
