"""The design report: HTML in headless Chromium, PDF through pypdfium2, escaping, atomic writing.

The result dictionary is built here from the real code (the CTCR maps of case I and case II, the
rightmost roots at some named points, a coarse spectral grid for the dominant-root figure and a
linear delayed simulation), so the report is rendered from the same kind of data the pipeline
produces. Chromium is driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``,
file descriptors 3 and 4), with no extra Python package.
"""

from __future__ import annotations

import base64
import fcntl
import io
import json
import re
import os
import queue
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402

from ctcr.roots import rightmost_roots  # noqa: E402
from ctcr.serialize import map_to_dict  # noqa: E402
from ctcr.spectral import generator_eigenvalues  # noqa: E402
from design.scheduling.regions import regions_of  # noqa: E402
from ctcr.stability_map import stability_map  # noqa: E402
from tests.reference.delay_equation import pulse_forcing, simulate_delay_system  # noqa: E402
from problems.load import load_problem  # noqa: E402
from reports import render  # noqa: E402
from reports.figures import dominant_map_figure, save, stability_map_figure  # noqa: E402
from reports.interactive import script_source  # noqa: E402
from reports.render import ReportError, package_versions, render_html, write_report  # noqa: E402
from tests.test_pdf_layout import assert_layout  # noqa: E402

CHROMIUM = shutil.which("chromium") or (
    "/usr/bin/chromium" if os.path.exists("/usr/bin/chromium") else None
)
EVIL = "<script>alert(1)</script>"

# The paper's claims (docs/theory.md, section 5) that this test checks against the printed model:
# (claim, point, case, what the paper says, verdict the paper gives).
CLAIMS = [
    ("P1 stable in case I", "P1", "case_i", "stable", "stable"),
    ("P1 stable in case II", "P1", "case_ii", "stable", "stable"),
    ("P4 stable in case II", "P4", "case_ii", "stable, Re s_dom = -0.8", "stable"),
    ("P5 stable in case II", "P5", "case_ii", "stable, same pocket as P4", "stable"),
    ("P6 unstable in case II", "P6", "case_ii", "unstable", "unstable"),
    ("P7 stable in case II", "P7", "case_ii", "stable", "stable"),
    ("(0.2, 1.0) stable in case II", "Q", "case_ii", "stable", "stable"),
]
# Grey-level standard deviation (0-255) below which an image region counts as blank: a
# uniform region has 0, anti-aliased text or one thin line on white already gives > 10.
BLANK_STD = 8.0
# Fraction of pixels darker than 200/255 below which a region counts as empty.
MIN_INK = 0.01


def _plot_response(t, e, labels, path, title):
    fig, ax = plt.subplots(figsize=(6.2, 3.0))
    for k, lab in enumerate(labels):
        ax.plot(t, e[:, k], lw=1.0, ls=("-", "--", ":", "-.")[k % 4], color="k", label=lab)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("error (m, rad)")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7)
    save(fig, path)


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    """(result, figures, info, out_dir): a report of case I and case II rendered once."""
    fig_dir = tmp_path_factory.mktemp("figs")
    out = tmp_path_factory.mktemp("report") / "out"
    probs = {k: load_problem(k) for k in ("case_i", "case_ii")}
    pr = probs["case_ii"]
    cases, maps, figures = {}, {}, {}
    for key, prob in probs.items():
        m = stability_map(prob.system, prob.box_list)
        maps[key] = m
        d = map_to_dict(m)
        d["points"] = {n: {**m.query(p).__dict__, "tau": list(p)} for n, p in prob.points.items()}
        name = f"map_{key}.png"
        stability_map_figure(m, fig_dir / name, title=prob.title, points=prob.points)
        figures[name] = fig_dir / name
        cases[key] = {
            "title": prob.title,
            "alpha": prob.alpha,
            "K": prob.K.tolist(),
            "map": d,
            "problem_sha256": prob.sha256,
            "figures": {"map": {"file": name, "paper": "Fig. 3" if key == "case_i" else "Fig. 4"}},
        }
    # Dominant-root data for case II: a coarse spectral grid for the figure, certified roots at
    # three named points for the table.
    s = pr.system
    t1, t2 = np.linspace(0.0, 0.3, 13), np.linspace(0.0, 1.5, 16)
    z = np.array(
        [[generator_eigenvalues(s.A0, s.A, (a, b), 10).real.max() for a in t1] for b in t2]
    )
    dominant_map_figure(
        t1, t2, z, fig_dir / "dominant_case_ii.svg", title=pr.title, points=pr.points
    )
    figures["dominant_case_ii.svg"] = fig_dir / "dominant_case_ii.svg"
    pts = {}
    for n in ("P1", "P3", "P6"):
        r = rightmost_roots(s, pr.points[n], count=2)
        ctcr_n = cases["case_ii"]["map"]["points"][n]["unstable_roots"]
        pts[n] = {
            "tau": list(pr.points[n]),
            "real": r.dominant.real,
            "imag": r.dominant.imag,
            "time_constant": 1.0 / abs(r.dominant.real),
            "unstable_roots": r.unstable_count(),
            "ctcr_unstable_roots": ctcr_n,
            "agree": r.unstable_count() == ctcr_n,
        }
    cases["case_ii"]["dominant"] = {
        "method": "Chebyshev collocation, Newton-polished",
        "points": pts,
    }
    cases["case_ii"]["figures"]["dominant"] = {"file": "dominant_case_ii.svg", "paper": "Fig. 8"}
    # Simulations of the linear delayed error dynamics.
    labels = list(pr.state_names)
    tr = simulate_delay_system(s, pr.points["P1"], 3.0, history=np.array([0.01, 0.02, 0.0, 0.0]))
    _plot_response(tr.t, tr.e, labels, fig_dir / "track.png", "case II at P1")
    figures["track.png"] = fig_dir / "track.png"
    f, br = pulse_forcing([0.0, 0.0, 1.0, 0.0], 0.5, 0.01)
    di = simulate_delay_system(s, pr.points["P3"], 3.0, forcing=f, forcing_breaks=br)
    _plot_response(di.t, di.e, labels, fig_dir / "dist.png", "case II at P3")
    figures["dist.png"] = fig_dir / "dist.png"
    repro = []
    for claim, point, case, says, verdict in CLAIMS:
        got = cases[case]["map"]["points"][point]
        repro.append(
            {
                "claim": claim,
                "point": point,
                "case": case,
                "tau": got["tau"],
                "paper": says,
                "computed": f"{got['verdict']} ({got['unstable_roots']} unstable roots)",
                "agree": got["verdict"] == verdict,
            }
        )
    best = pts["P3"]
    # Schedule or re-tune, and speed against tracking: rows of the same shape as the main job's,
    # from the numbers computed above (each case's gain at two of its points; RMS of the linear
    # simulation's first error as the tracking error), the answer by the design layer's rule.
    from design.studies.compare import answer
    from design.search.front import non_dominated
    from reports.pareto_figure import pareto_figure

    rms = float(np.sqrt(np.mean(tr.e[:, 0] ** 2)))
    rows = []
    for key, name, label in (
        ("case_ii", "P3", "schedule only"),
        ("case_ii", "P1", "retune only"),
        ("case_ii", "P3", "joint: retune, then schedule"),
    ):
        tau = pr.points[name]
        r = rightmost_roots(probs[key].system, tau, count=2)
        k = int(regions_of(maps[key]).pocket_of(np.array([tau]), 0.0)[0])
        rows.append(
            {
                "route": label,
                "tau": list(tau),
                "free_entries": [float(probs[key].K[i, j]) for i, j in ((0, 0), (0, 2))],
                "re_sdom": float(r.dominant.real),
                "stable_area": maps[key].stable_area,
                "pocket_area": maps[key].pockets[k].area if k >= 0 else None,
                "tracking_rms": {"x": rms, "theta": None},
                "seconds": 0.5 + len(rows),
                "feasible": True,
                "joint_winner": label.startswith("joint"),
            }
        )
    sor_points = [
        {
            "start": "P3",
            "inherent": list(pr.points["P3"]),
            "winner": "joint: retune, then schedule",
            "joint_seconds": 2.5,
            "rows": rows,
        }
    ]
    sor = {
        "method": f"Test rows of {EVIL}.",
        "points": sor_points,
        "answer": answer(sor_points),
        "entries": [[0, 0], [0, 2]],
        "tracked": [{"name": "x", "unit": "m"}, {"name": "theta", "unit": "rad"}],
        "seconds_meaning": "seconds per route",
    }
    cands = [
        {
            "source": f"{key} at {n}",
            "radius": None,
            "K": probs[key].K.tolist(),
            "re_sdom": float(pts[n]["real"]) if key == "case_ii" else -0.05,
            "rms_x_m": rms * (1 + i),
            "rms_theta_rad": None,
            "certified": True,
        }
        for i, (key, n) in enumerate((("case_ii", "P1"), ("case_ii", "P3"), ("case_i", "P1")))
    ]
    front = non_dominated([(c["re_sdom"], c["rms_x_m"]) for c in cands])
    meet = [i for i, c in enumerate(cands) if c["rms_x_m"] <= 2 * rms]
    pareto = {
        "method": "Test candidates.",
        "tau": list(pr.points["P3"]),
        "candidates": cands,
        "front": front,
        "bound_x_m": 2 * rms,
        "best_meeting": min(meet, key=lambda i: cands[i]["re_sdom"]),
        "chosen": 0,
        "chosen_label": "the first candidate",
        "seconds": 1.0,
        "figures": [{"file": "pareto.png", "caption": "Speed against tracking"}],
    }
    pareto_figure(pareto, fig_dir / "pareto.png", chosen=0)
    figures["pareto.png"] = fig_dir / "pareto.png"
    # speed against delay margin: case II's gain and a scaled copy at P3, their certified
    # rightmost roots and exact delay margins (ctcr.margin)
    from ctcr.margin import delay_margin
    from design.search.margin_front import non_dominated_pairs
    from reports.margin_figure import margin_front_figure

    mpts = []
    for label, scale in (("case II gain", 1.0), ("case II gain x 0.8", 0.8)):
        sk = probs["case_ii"].with_gain(probs["case_ii"].K, probs["case_ii"].alpha * scale).system
        m = delay_margin(sk, pr.points["P3"], reach=0.3)
        rr = rightmost_roots(sk, pr.points["P3"], count=2)
        mpts.append(
            {
                "source": label,
                "floor": None,
                "re_sdom": float(rr.dominant.real),
                "delay_margin": m.value,
                "margin_capped": m.capped,
                "certified": bool(rr.certified),
            }
        )
    margin_front = {
        "method": "Test points.",
        "tau": list(pr.points["P3"]),
        "points": mpts,
        "front": non_dominated_pairs([(c["re_sdom"], -c["delay_margin"]) for c in mpts]),
        "chosen": {"label": "case II gain", **{k: mpts[0][k] for k in ("re_sdom", "delay_margin")}},
        "statement": "Test statement.",
        "seconds": 1.0,
        "figures": [{"file": "margin_front.png", "caption": "Speed against delay margin"}],
    }
    margin_front_figure(margin_front, fig_dir / "margin_front.png")
    figures["margin_front.png"] = fig_dir / "margin_front.png"
    result = {
        "summary": "Test report built from the real maps of case I and case II.",
        "problem": {
            "title": f"{EVIL} cart-pendulum",
            "description": pr.description,
            "source": pr.source,
            "sha256": pr.sha256,
            "model": pr.model,
            "parameters": {
                k: getattr(pr.parameters, k) for k in pr.parameters.__dataclass_fields__
            },
            "state_names": list(pr.state_names),
            "input_names": list(pr.input_names),
            "A": pr.plant_A.tolist(),
            "B": pr.plant_B.tolist(),
            "lines": {
                "kind": pr.line_kind,
                "names": list(s.names),
                "groups": [list(g) for g in pr.lines],
            },
            "box": pr.box_list,
            "inherent": list(pr.inherent),
            "sample_period": pr.sample_period,
            "points": {k: list(v) for k, v in pr.points.items()},
        },
        "design": {
            "method": "Scale the paper's gain by alpha and map each candidate.",
            "candidates": [
                {
                    "name": key,
                    "alpha": c["alpha"],
                    "K": c["K"],
                    "pockets": len(c["map"]["pockets"]),
                    "stable_area": c["map"]["stable_area"],
                    "chosen": key == "case_ii",
                }
                for key, c in cases.items()
            ],
        },
        "cases": cases,
        "schedule": {
            "case": "case_ii",
            "inherent": list(pr.inherent),
            "scheduled": best["tau"],
            "real": best["real"],
            "imag": best["imag"],
            "margin": regions_of(maps["case_ii"]).boundary_distance(best["tau"]),
            "margin_definition": "distance to the nearest stability boundary",
            "rationale": "The best point tested.",
        },
        "schedule_or_retune": sor,
        "pareto": pareto,
        "margin_front": margin_front,
        "simulations": [
            {
                "kind": "tracking",
                "title": "Tracking at P1, case II",
                "case": "case_ii",
                "point": "P1",
                "tau": list(pr.points["P1"]),
                "figures": ["track.png"],
                "metrics": [
                    {
                        "name": "peak |x| error",
                        "value": float(np.abs(tr.e[:, 0]).max()),
                        "unit": "m",
                    }
                ],
            },
            {
                "kind": "disturbance",
                "title": "Disturbance at P3, case II",
                "case": "case_ii",
                "point": "P3",
                "tau": list(pr.points["P3"]),
                "figures": ["dist.png"],
            },
        ],
        "reproduction": repro,
        "provenance": {"command": "delaysched report --out out", "versions": package_versions()},
    }
    info = write_report(result, out, figures)
    return result, figures, info, out


# ------------------------------------------------------------------------- Chromium over CDP


class Chromium:
    """Headless Chromium driven by the DevTools protocol over a pipe (fds 3 and 4)."""

    FLAGS = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--remote-debugging-pipe",
    ]

    def __init__(self, exe: str):
        self.profile = tempfile.mkdtemp(prefix="chromium-profile-")
        cmd_r, self._cmd_w = os.pipe()
        self._resp_r, resp_w = os.pipe()
        # Move the child's ends above 10 so the dup2 onto 3 and 4 cannot clobber them.
        a = fcntl.fcntl(cmd_r, fcntl.F_DUPFD_CLOEXEC, 10)
        b = fcntl.fcntl(resp_w, fcntl.F_DUPFD_CLOEXEC, 10)
        os.close(cmd_r)
        os.close(resp_w)

        def child_fds():
            os.dup2(a, 3)
            os.dup2(b, 4)

        self.proc = subprocess.Popen(
            [exe, *self.FLAGS, f"--user-data-dir={self.profile}", "about:blank"],
            preexec_fn=child_fds,
            close_fds=False,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        os.close(a)
        os.close(b)
        self._q: queue.Queue = queue.Queue()
        self._id = 0
        self.events: list = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        buf = b""
        while True:
            chunk = os.read(self._resp_r, 1 << 16)
            if not chunk:
                self._q.put(None)
                return
            buf += chunk
            while b"\0" in buf:
                msg, buf = buf.split(b"\0", 1)
                self._q.put(json.loads(msg))

    def send(self, method, params=None, session=None, timeout=30.0):
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._cmd_w, json.dumps(msg).encode() + b"\0")
        while True:
            reply = self._q.get(timeout=timeout)
            if reply is None:
                raise RuntimeError("Chromium closed the DevTools pipe")
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)

    def wait_event(self, method, timeout=30.0):
        for ev in self.events:
            if ev.get("method") == method:
                return ev
        while True:
            ev = self._q.get(timeout=timeout)
            if ev is None:
                raise RuntimeError("Chromium closed the DevTools pipe")
            self.events.append(ev)
            if ev.get("method") == method:
                return ev

    def inspect(self, html_path: Path) -> dict:
        """Load a file in a fresh tab; its console errors, requests, images and DOM facts."""
        self.events = []
        target = self.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        ses = self.send("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.send(f"{domain}.enable", session=ses)
        self.send(
            "Emulation.setDeviceMetricsOverride",
            {"width": 1100, "height": 900, "deviceScaleFactor": 1, "mobile": False},
            session=ses,
        )
        url = html_path.resolve().as_uri()
        self.events = []
        self.send("Page.navigate", {"url": url}, session=ses)
        self.wait_event("Page.loadEventFired")
        js = """JSON.stringify({
          images: [...document.images].map(i => { const r = i.getBoundingClientRect();
            return {complete: i.complete, w: i.naturalWidth, h: i.naturalHeight,
                    x: r.left + window.scrollX, y: r.top + window.scrollY,
                    width: r.width, height: r.height, mime: i.src.slice(0, 22)}; }),
          scripts: document.querySelectorAll('script').length,
          h1: document.querySelector('h1') ? document.querySelector('h1').textContent : null,
          body: document.body.innerText,
          ids: [...document.querySelectorAll('h2[id]')].map(h => h.id),
          reproRows: document.querySelectorAll('table.reproduction tbody tr').length})"""
        facts = json.loads(
            self.send("Runtime.evaluate", {"expression": js, "returnByValue": True}, session=ses)[
                "result"
            ]["value"]
        )
        shots = []
        for im in facts["images"]:
            clip = {
                "x": im["x"],
                "y": im["y"],
                "width": max(im["width"], 1),
                "height": max(im["height"], 1),
                "scale": 1,
            }
            png = self.send(
                "Page.captureScreenshot",
                {"format": "png", "clip": clip, "captureBeyondViewport": True},
                session=ses,
            )["data"]
            shots.append(Image.open(io.BytesIO(base64.b64decode(png))).convert("L"))
        errors, requests = [], []
        for ev in self.events:
            m, p = ev.get("method"), ev.get("params", {})
            if m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                errors.append(" ".join(str(a.get("value")) for a in p.get("args", [])))
            elif m == "Runtime.exceptionThrown":
                errors.append(p["exceptionDetails"].get("text", "exception"))
            elif m == "Log.entryAdded" and p["entry"]["level"] == "error":
                errors.append(p["entry"]["text"])
            elif m == "Network.requestWillBeSent":
                u = p["request"]["url"]
                if not (u == url or u.startswith("data:")):
                    requests.append(u)
        self.send("Target.closeTarget", {"targetId": target})
        return {**facts, "errors": errors, "requests": requests, "shots": shots}

    def close(self):
        try:
            self.send("Browser.close", timeout=10)
        except (RuntimeError, OSError, queue.Empty):
            self.proc.terminate()
        try:
            self.proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._cmd_w)
        shutil.rmtree(self.profile, ignore_errors=True)


@pytest.fixture(scope="module")
def chromium():
    if CHROMIUM is None:
        pytest.skip(
            "Chromium is not installed (Debian: apt-get install chromium); "
            "the HTML report cannot be checked in a browser"
        )
    browser = Chromium(CHROMIUM)
    yield browser
    browser.close()


def _blank(img: Image.Image) -> bool:
    a = np.asarray(img, dtype=float)
    return a.std() < BLANK_STD or (a < 200).mean() < MIN_INK


# ------------------------------------------------------------------------- HTML


def test_html_loads_offline_in_chromium_with_every_figure_drawn(paper, chromium):
    result, figures, info, out = paper
    page = chromium.inspect(out / "report.html")
    assert page["errors"] == []
    assert page["requests"] == []
    assert len(page["images"]) == len(info["figures"]) == len(figures) == 7  # with the margin front
    for im, shot, fig in zip(page["images"], page["shots"], info["figures"]):
        assert im["complete"] and im["w"] > 0 and im["h"] > 0, fig
        assert im["mime"].startswith("data:" + fig["mime"])
        assert not _blank(shot), f"figure {fig['name']} is blank on screen"
    # every section, in the report's order: the paper's reproduction in the appendix, last
    ids = [i for i in page["ids"] if i != "appendix"]  # the appendix's own heading
    assert ids == info["sections"] and page["ids"].count("appendix") == 1
    assert sorted(ids) == sorted(s for s, _ in render.SECTIONS)
    assert ids[-2:] == ["reproduction", "provenance"]  # the provenance is back matter
    assert page["reproRows"] == len(result["reproduction"])
    # The problem title is text, not markup: the one <script> element is the package's own
    # (reports/templates/report.js; this result has no grid data block), the text is visible.
    assert page["scripts"] == 1
    assert f"{EVIL} cart-pendulum" in page["h1"]
    assert EVIL in page["body"]


def test_browser_check_detects_requests_console_errors_and_blank_figures(chromium, tmp_path):
    white = io.BytesIO()
    Image.new("RGB", (80, 60), "white").save(white, format="PNG")
    uri = "data:image/png;base64," + base64.b64encode(white.getvalue()).decode()
    bad = tmp_path / "bad.html"
    bad.write_text(
        f'<!DOCTYPE html><html><body><img src="{uri}">'
        '<img src="http://127.0.0.1:9/x.png"><script>console.error("boom")</script>'
        "</body></html>",
        encoding="utf-8",
    )
    page = chromium.inspect(bad)
    assert "http://127.0.0.1:9/x.png" in page["requests"]
    assert "boom" in page["errors"]
    assert _blank(page["shots"][0])
    assert page["images"][1]["w"] == 0
    assert page["scripts"] == 1


def test_html_is_one_offline_file_with_escaped_text(paper):
    result, figures, info, out = paper
    html = (out / "report.html").read_text(encoding="utf-8")
    script, source = script_source()  # the one script, allowed by its hash and nothing else
    assert html.count("<script") == 1 and f"<script>{script}</script>" in html
    assert f'script-src {source}">' in html and "unsafe-eval" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    for attr in ("src=", "href="):
        for chunk in html.split(attr)[1:]:
            target = chunk[1:].split(chunk[0], 1)[0]
            assert target.startswith(
                ("data:image/png;base64,", "data:image/svg+xml;base64,", "#")
            ), target[:60]
    assert "<link" not in html and "@import" not in html and "url(" not in html
    assert "default-src 'none'" in html


# ------------------------------------------------------------------------- PDF


def test_pdf_pages_figures_and_reproduction_text(paper):
    import pypdfium2 as pdfium
    import pypdfium2.raw as raw

    result, figures, info, out = paper
    pdf = pdfium.PdfDocument(str(out / "report.pdf"))
    n = len(pdf)
    assert n == info["pages"] >= 5
    # Text of each page with runs of white space (line breaks inside table cells) as one space.
    texts = [" ".join(pdf[i].get_textpage().get_text_range().split()) for i in range(n)]
    for i, t in enumerate(texts):
        assert f"Page {i + 1} of {n}" in t
    whole = "\n".join(texts)
    assert "Reproduction of the paper's claims" in whole
    repro_pages = [i for i, t in enumerate(texts) if "the workbench computes" in t]
    assert len(repro_pages) == 1, "the reproduction table is split across pages"
    page_text = texts[repro_pages[0]]
    for row in result["reproduction"]:
        assert row["claim"] in page_text
        assert " ".join(row["computed"].split()) in page_text
    assert EVIL in whole
    for heading in ("Schedule the delays or re-tune the gain?", "Speed against tracking"):
        assert heading in whole
    assert result["schedule_or_retune"]["answer"] in whole
    n_png = sum(f["mime"] == "image/png" for f in info["figures"])
    images = 0
    for fig in info["figures"]:
        on = [i for i, t in enumerate(texts) if f"Figure {fig['number']}." in t]
        assert len(on) == 1, fig
        page = pdf[on[0]]
        kind = raw.FPDF_PAGEOBJ_IMAGE if fig["mime"] == "image/png" else raw.FPDF_PAGEOBJ_FORM
        objs = [o for o in page.get_objects(max_depth=0) if o.type == kind]
        assert objs, f"no drawn figure on page {on[0] + 1} for {fig['name']}"
        left = min(o.get_bounds()[0] for o in objs)
        bottom = min(o.get_bounds()[1] for o in objs)
        right = max(o.get_bounds()[2] for o in objs)
        top = max(o.get_bounds()[3] for o in objs)
        scale = 1.5
        img = page.render(scale=scale).to_pil().convert("L")
        h = page.get_size()[1]
        crop = img.crop(
            (
                int(left * scale),
                int((h - top) * scale),
                int(right * scale),
                int((h - bottom) * scale),
            )
        )
        assert not _blank(crop), f"figure {fig['name']} is blank in the PDF"
    for i in range(n):
        images += sum(o.type == raw.FPDF_PAGEOBJ_IMAGE for o in pdf[i].get_objects())
    assert images == n_png


def test_pdf_layout(paper):
    """No page less than a quarter full but the last, no heading or caption ending a page."""
    assert_layout(paper[3] / "report.pdf")


# ------------------------------------------------------------------------- sections


def _tiny_result(title="Small problem"):
    return {
        "problem": {
            "title": title,
            "A": [[0.0, 1.0], [-1.0, -0.5]],
            "state_names": ["q", "q_dot"],
            "box": [[0.0, 1.0]],
        },
        "reproduction": [{"claim": "c1", "paper": "stable", "computed": "stable", "agree": True}],
    }


def test_absent_sections_are_omitted_and_named(tmp_path):
    html, info = render_html(_tiny_result(), figures={}, out_dir=tmp_path)
    assert info["sections"] == ["problem", "methods", "reproduction"]  # reproduction: appendix
    assert info["figures"] == []
    for heading in (
        "Stability maps",
        "Dominant-root maps",
        "Tracking",
        "Provenance",
        "Delay-scheduling recommendation",
        "Schedule the delays or re-tune the gain?",
        "Speed against tracking",
    ):
        assert f"{heading}</h2>" not in html
        assert heading in html.split("Not in this result")[1].split("</p>")[0]
    assert "<img" not in html and "Figure 1" not in html


def test_every_section_in_order(paper):
    result, figures, info, out = paper
    order = [s for s, _ in render.SECTIONS]
    assert sorted(info["sections"]) == sorted(order)
    assert info["omitted"] == []
    html = (out / "report.html").read_text(encoding="utf-8")
    pos = [html.index(f'<h2 id="{s}">') for s in info["sections"]]
    assert pos == sorted(pos)
    # the main body in the order of SECTIONS, then Appendix A (the reproduction of the paper
    # and the sections whose figures are all analogues of the paper's), in the same order
    app = html.index('<h2 class="appendix" id="appendix">Appendix A: reproduction of the paper')
    main = [s for s in info["sections"] if html.index(f'<h2 id="{s}">') < app]
    *appendix, back = [s for s in info["sections"] if s not in main]
    assert main == [s for s in order if s in main]
    assert appendix == [s for s in order if s in appendix] and "reproduction" in appendix
    assert {"problem", "design", "schedule", "methods"} <= set(main)
    assert back == "provenance"  # back matter, after the appendix
    # figures are numbered in the order they are printed
    nums = [int(n) for n in re.findall(r'<span class="fignum">Figure (\d+)\.</span>', html)]
    assert nums == list(range(1, len(nums) + 1))


def test_retune_and_pareto_sections_show_the_result_numbers(paper):
    result, figures, info, out = paper
    html = (out / "report.html").read_text(encoding="utf-8")
    sec = html.split('<h2 id="retune">')[1].split("<h2 ")[0]
    assert render.paragraphs(result["schedule_or_retune"]["answer"]).split("</p>")[0][3:] in sec
    for row in result["schedule_or_retune"]["points"][0]["rows"]:
        assert row["route"] in sec
        for key in ("re_sdom", "pocket_area", "stable_area"):
            assert f'<td class="n">{render.fmt_num(row[key])}</td>' in sec, key
        assert f'<td class="n">{render.fmt_num(row["tracking_rms"]["x"])}</td>' in sec
        assert render.fmt_num(row["seconds"], 3) in sec
    assert "RMS x error, twin (m)" in sec and "RMS theta error, twin (rad)" in sec
    assert "(joint mode's pick)" in sec and "K (K00, K02)" in sec
    assert "&lt;script&gt;" in sec
    sec = html.split('<h2 id="pareto">')[1].split("<h2 ")[0]
    p = result["pareto"]
    best = p["candidates"][p["best_meeting"]]
    assert (
        f"Best Re s_dom that meets the {render.fmt_num(p['bound_x_m'])} m bound: "
        f"{render.fmt_num(best['re_sdom'])} 1/s"
    ) in sec
    assert sec.count('class="chosen"') == 1 and "(best within the bound)" in sec
    assert sec.count("<img") == 1


@pytest.mark.parametrize(
    "mutate, message",
    [
        (
            lambda r: r["pareto"].update(best_meeting=9),
            r"result\.pareto\.best_meeting: must be an "
            r"index into the 3 candidates, got 9",
        ),
        (
            lambda r: r["schedule_or_retune"].pop("answer"),
            r"result\.schedule_or_retune\.answer: is required",
        ),
        (
            lambda r: r["schedule_or_retune"]["points"][0]["rows"][1].pop("route"),
            r"result\.schedule_or_retune\.points\[0\]\.rows\[1\]\.route: is required",
        ),
    ],
)
def test_bad_retune_or_pareto_data_is_refused(paper, tmp_path, mutate, message):
    import copy

    result, figures, _, _ = paper
    r = copy.deepcopy(result)
    mutate(r)
    with pytest.raises(ReportError, match=message):
        render_html(r, figures)


# ------------------------------------------------------------------------- atomic writing


def _old_report(out: Path):
    out.mkdir(parents=True, exist_ok=True)
    (out / "report.html").write_text("old html", encoding="utf-8")
    (out / "report.pdf").write_bytes(b"old pdf")


def _assert_old_intact(out: Path):
    assert (out / "report.html").read_text(encoding="utf-8") == "old html"
    assert (out / "report.pdf").read_bytes() == b"old pdf"
    assert [p.name for p in out.parent.iterdir() if p.name.startswith(".")] == []


def test_missing_figure_fails_before_writing(paper, tmp_path):
    result, figures, info, _ = paper
    out = tmp_path / "out"
    _old_report(out)
    broken = {**figures, "track.png": tmp_path / "nowhere" / "track.png"}
    with pytest.raises(
        ReportError,
        match=r"result\.simulations\[0\]\.figures\[0\]: figure file "
        r".*nowhere/track\.png does not exist",
    ):
        write_report(result, out, broken)
    _assert_old_intact(out)


def test_pdf_failure_leaves_no_report(monkeypatch, tmp_path):
    import weasyprint.document

    def half_written(self, target=None, *args, **kwargs):
        Path(target).write_bytes(b"%PDF-1.7 half")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(weasyprint.document.Document, "write_pdf", half_written)
    fresh = tmp_path / "fresh"
    with pytest.raises(ReportError, match="PDF: WeasyPrint failed: OSError: .*No space left"):
        write_report(_tiny_result(), fresh, figures={})
    assert not (fresh / "report.html").exists() and not (fresh / "report.pdf").exists()
    old = tmp_path / "old"
    _old_report(old)
    with pytest.raises(ReportError, match="No space left"):
        write_report(_tiny_result(), old, figures={})
    _assert_old_intact(old)


def test_failed_move_restores_previous_report(monkeypatch, tmp_path):
    out = tmp_path / "out"
    _old_report(out)
    real_replace = os.replace

    def flaky(src, dst):  # the new PDF cannot be moved in; the HTML already was
        if Path(src).name == "report.pdf" and Path(dst) == out / "report.pdf":
            raise OSError(5, "Input/output error")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", flaky)  # the report set (reports.fileset) moves
    with pytest.raises(ReportError, match="could not move the report"):
        write_report(_tiny_result(), out, figures={})
    _assert_old_intact(out)


def test_success_replaces_old_report_and_leaves_no_temporary(tmp_path):
    out = tmp_path / "out"
    _old_report(out)
    info = write_report(_tiny_result(), out, figures={})
    assert (out / "report.pdf").read_bytes().startswith(b"%PDF")
    assert "Small problem" in (out / "report.html").read_text(encoding="utf-8")
    assert info["pages"] >= 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    assert_layout(out / "report.pdf")


def test_pdf_engine_refuses_external_resources(tmp_path):
    with pytest.raises(ReportError, match="external resources: file:///etc/hostname"):
        render.write_pdf(
            '<html><body><img src="file:///etc/hostname"></body></html>', tmp_path / "x.pdf"
        )


# ------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "mutate, message",
    [
        (
            lambda r: r["reproduction"][0].pop("agree"),
            r"result\.reproduction\[0\]\.agree: is required",
        ),
        (
            lambda r: r["reproduction"][0].update(agree="yes"),
            r"result\.reproduction\[0\]\.agree: must be true, false or null, got 'yes'",
        ),
        (lambda r: r["problem"].update(A=[[1.0, 2.0], [3.0]]), r"result\.problem\.A\[1\]: has 1"),
        (lambda r: r["problem"].update(sample_period=float("nan")), r"result: is not plain JSON"),
        (
            lambda r: r.update(simulations=[{"kind": "step", "title": "x"}]),
            r"result\.simulations\[0\]\.kind: must be 'tracking' or 'disturbance', got 'step'",
        ),
        (
            lambda r: r.update(cases={"c": {"title": "c", "figures": {"map": "m.png"}}}),
            r"result\.cases\.c\.figures\.map: figure 'm\.png' is not among the figures "
            r"given \(none\)",
        ),
    ],
)
def test_bad_result_is_refused_with_the_field(tmp_path, mutate, message):
    r = _tiny_result()
    mutate(r)
    with pytest.raises(ReportError, match=message):
        write_report(r, tmp_path / "out", figures={})
    assert not (tmp_path / "out" / "report.html").exists()


def test_figure_that_is_not_an_image_is_refused(tmp_path):
    fake = tmp_path / "fig.png"
    fake.write_text("not a png", encoding="utf-8")
    r = _tiny_result()
    r["cases"] = {"c": {"title": "c", "figures": {"map": "fig.png"}}}
    with pytest.raises(ReportError, match="neither a PNG nor an SVG"):
        write_report(r, tmp_path / "out", figures={"fig.png": fake})
    # With figures=None the names are files inside out_dir.
    (tmp_path / "out").mkdir()
    Image.new("RGB", (20, 10), "black").save(tmp_path / "out" / "fig.png")
    info = write_report(r, tmp_path / "out", figures=None)
    assert [f["name"] for f in info["figures"]] == ["fig.png"]


def test_dominant_map_figure_checks_shapes(tmp_path):
    with pytest.raises(ValueError, match=r"real must have shape \(len\(tau2\), len\(tau1\)\)"):
        dominant_map_figure([0, 1, 2], [0, 1], np.zeros((3, 2)), tmp_path / "d.png")
    with pytest.raises(ValueError, match="no finite value"):
        dominant_map_figure([0, 1], [0, 1], np.full((2, 2), np.nan), tmp_path / "d.png")
