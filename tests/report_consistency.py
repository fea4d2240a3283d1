"""A report's sections agree: every quantity printed in two places has one value.

:func:`consistency_problems` reads a report's ``result.json``, its ``report.html`` and the text
of its ``report.pdf`` and checks, where the report has them:

- the recommendation (page 1: its headline, its gain matrix and its table) against the chosen
  row of the design section's candidate table, against the recommended design's entry of the
  schedule section and against the chosen candidate in ``result.json``: gain entries (or
  alpha), delays, Re s_dom, time constant, the distance to the nearest boundary and the safe
  jitter margin (samples in one place, time in the other: converted with the sample period);
- the dominant-root section: no "best point" off the sample grid passed off as the schedule's;
  the scheduled point it prints is the schedule section's point of that case;
- pockets numbered one way: the pocket a schedule entry names (its table and its text) is the
  row of that number in the case's pocket table, and the scheduled point lies inside that
  pocket's polygon (or interval) of the exact map in ``result.json`` (shapely): an independent
  check of the numbering;
- time constants only where the point is stable, and there 1/|Re s_dom| of the printed root
  (computed here, to the printed precision);
- single delays printed as values (``0.002 s``, never ``[0.002] s`` or ``(+[2] samples)``), in
  the HTML and in the PDF's text.

Two printed numbers are "one value" when they agree to the fewer significant digits the two
print (the tables print 4, a candidate's name prints alpha with 5).
"""

from __future__ import annotations

import html as html_lib
import json
import re
from html.parser import HTMLParser
from pathlib import Path

NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?"
#: The printed time constant against 1/|Re s_dom| of the printed root: both carry 4 significant
#: digits, so they agree to a few parts in 10^4; 2e-3 leaves room for the rounding of both.
TC_RTOL = 2e-3


def _text(fragment: str) -> str:
    return " ".join(html_lib.unescape(re.sub(r"<[^>]+>", " ", fragment)).split())


class _Tables(HTMLParser):
    """The tables of an HTML fragment: ``[{"cls", "caption", "rows": [[cell text]]}]``."""

    def __init__(self):
        super().__init__()
        self.tables: list[dict] = []
        self._cell: list | None = None
        self._cap: list | None = None
        self._last_cap = ""

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self.tables.append({"cls": a.get("class") or "", "caption": self._last_cap, "rows": []})
        elif tag == "tr" and self.tables:
            self.tables[-1]["rows"].append([])
        elif tag in ("td", "th") and self.tables:
            self._cell = []
        elif tag == "br" and self._cell is not None:
            self._cell.append(" ")
        elif tag == "p" and "tcap" in (a.get("class") or "").split():
            self._cap = []

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1]["rows"][-1].append(" ".join("".join(self._cell).split()))
            self._cell = None
        elif tag == "p" and self._cap is not None:
            self._last_cap = " ".join("".join(self._cap).split())
            self._cap = None
        elif tag == "table":
            self._last_cap = ""

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        if self._cap is not None:
            self._cap.append(data)


def tables(fragment: str) -> list[dict]:
    """The tables of ``fragment`` (see :class:`_Tables`)."""
    p = _Tables()
    p.feed(fragment)
    return p.tables


def sections(html: str) -> dict:
    """``{section id: its HTML}`` (``recommendation``, ``sec-design``, ``sec-schedule``, ...)."""
    return {
        m.group(1): m.group(2)
        for m in re.finditer(r'<section[^>]*\bid="([^"]+)"[^>]*>(.*?)</section>', html, re.S)
    }


def blocks(fragment: str) -> list[tuple[str, str]]:
    """``[(h3 title, its HTML up to the next h3)]`` of a section."""
    parts = re.split(r"<h3[^>]*>(.*?)</h3>", fragment, flags=re.S)
    return [(_text(parts[i]), parts[i + 1]) for i in range(1, len(parts) - 1, 2)]


def numbers(text: str) -> list[float]:
    return [float(x) for x in re.findall(NUM, text.replace("\u2212", "-"))]


def _digits(s: str) -> int:
    m = re.fullmatch(r"[-+]?(\d*)\.?(\d*)(?:e[-+]?\d+)?", s.strip())
    if not m:
        return 4
    d = (m.group(1) + m.group(2)).lstrip("0")
    return max(len(d), 1)


def same(a: str, b: str) -> bool:
    """Two printed numbers (or tuples of them) hold one value: equal to the fewer significant
    digits printed."""
    xa = re.findall(NUM, a.replace("\u2212", "-"))
    xb = re.findall(NUM, b.replace("\u2212", "-"))
    if len(xa) != len(xb) or not xa:
        return False
    for s, t in zip(xa, xb):
        d = min(_digits(s), _digits(t))
        if f"{float(s):.{d}g}" != f"{float(t):.{d}g}":
            return False
    return True


def same_num(printed: str, value: float) -> bool:
    """A printed number against an exact value: the value rounded to the printed digits."""
    xs = re.findall(NUM, printed)
    if len(xs) != 1:
        return False
    d = _digits(xs[0])
    return f"{float(xs[0]):.{d}g}" == f"{value:.{d}g}"


def _rows(table: dict) -> dict:
    """``{first cell: second cell}`` of a two-column table."""
    return {r[0]: r[1] for r in table["rows"] if len(r) >= 2}


def _pick(rows: dict, start: str) -> str | None:
    return next((v for k, v in rows.items() if k.startswith(start)), None)


def _real(cell: str) -> float:
    return numbers(cell)[0]


def _chosen_candidate(r: dict) -> dict | None:
    d = r.get("design") or {}
    allc = d.get("all_candidates") or []
    flat = [g for gs in allc.values() for g in gs] if isinstance(allc, dict) else list(allc)
    K = ((r.get("recommendation") or {}).get("design") or {}).get("K")
    key = d.get("chosen_key")
    hit = [g for g in flat if (key is not None and g.get("key") == key) or g.get("K") == K]
    return hit[0] if hit else None


def _check_recommendation(r, secs, problems):
    rec = r.get("recommendation") or {}
    d = rec.get("design")
    if not d:
        return
    sp = (r.get("problem") or {}).get("sample_period") or rec.get("sample_period")
    rt = tables(secs["recommendation"])
    main = next(t for t in rt if "recommendation" in t["cls"])
    page1 = _rows(main)
    delays = _pick(page1, "delays")
    re_sdom = _pick(page1, "Re s_dom")
    tc = _pick(page1, "time constant")
    dist = _pick(page1, "delay margin")
    jitter = _pick(page1, "safe jitter margin")
    # the page-1 table against result.json
    for name, cell, value in (
        ("Re s_dom", re_sdom, d["re_sdom"]),
        ("delay margin", dist, d.get("delay_margin")),
    ):
        if value is not None and not same_num(cell or "", value):
            problems.append(f"recommendation: {name} printed {cell!r}, result.json {value!r}")
    # the headline against the table
    head = _text(secs["recommendation"].split("</p>")[0])
    tau_h = [float(x) for x in re.findall(rf"= ({NUM}) \S+ \(\+", head)]
    if tau_h and not same(delays, ", ".join(f"{t:.6g}" for t in tau_h)):
        problems.append(f"recommendation: headline delays {tau_h} against the table's {delays}")
    m = re.search(rf"Re s_dom = ({NUM})", head)
    if m and not same(m.group(1), re_sdom):
        problems.append(f"recommendation: headline Re s_dom {m.group(1)} against {re_sdom}")
    m = re.search(rf"time constant ({NUM})", head)
    if m and not same(m.group(1), tc or ""):
        problems.append(f"recommendation: headline time constant {m.group(1)} against {tc}")
    m = re.search(rf"delay margin ({NUM})", head)
    if m and not same(m.group(1), dist or ""):
        problems.append(f"recommendation: headline delay margin {m.group(1)} against {dist}")
    # the gain matrix on page 1
    mat = next((t for t in rt if "matrix" in t["cls"]), None)
    K_print = [row[1:] for row in mat["rows"][1:]] if mat else None
    # the design section's chosen row
    if "sec-design" in secs:
        ct = next(t for t in tables(secs["sec-design"]) if "candidates" in t["cls"])
        head_row, body = ct["rows"][0], ct["rows"][1:]
        chosen = [row for row in body if row[0].endswith("(chosen)")]
        if len(chosen) != 1:
            problems.append(f"design: {len(chosen)} rows marked chosen")
        else:
            row = dict(zip(head_row, chosen[0]))
            col = {k.split(" (")[0]: v for k, v in row.items()}
            for label, a, b in (
                ("delays / best point", delays, col.get("best point")),
                ("Re s_dom / Re s_dom there", re_sdom, col.get("Re s_dom there")),
            ):
                if b is None or not same(a, b):
                    problems.append(
                        f"recommendation {label}: {a!r} on page 1, {b!r} in the design table"
                    )
            jm = col.get("safe jitter margin")
            if jitter and jm and sp and not same_num(jm, float(jitter) * sp):
                problems.append(
                    f"recommendation: jitter margin {jitter} samples, {jm} in the design table"
                )
            name = chosen[0][0]
            if (
                "chosen: " in ct["caption"]
                and ct["caption"].split("chosen: ")[1] != name[: -len(" (chosen)")]
            ):
                problems.append(f"design: caption names {ct['caption']!r}, the row {name!r}")
            for i, j, x in re.findall(rf"K(\d)(\d) = ({NUM})", name):
                if K_print is None or not same(K_print[int(i)][int(j)], x):
                    problems.append(
                        f"recommendation: K{i}{j} = {x} in the design table, page 1 prints "
                        f"{None if K_print is None else K_print[int(i)][int(j)]}"
                    )
            m = re.search(rf"alpha = ({NUM})", name)
            cap = mat["caption"] if mat else ""
            m2 = re.search(rf"alpha = ({NUM})", cap)
            if m and (not m2 or not same(m.group(1), m2.group(1))):
                problems.append(
                    f"recommendation: alpha {m.group(1)} in the design table, page 1 {cap!r}"
                )
    # the schedule section's entry of the recommended design
    if "sec-schedule" in secs:
        mine = [
            b for t, b in blocks(secs["sec-schedule"]) if t.startswith("The recommended design")
        ]
        if len(mine) != 1:
            problems.append(f"schedule: {len(mine)} entries of the recommended design")
        else:
            s = _rows(tables(mine[0])[0])
            for label, a, b in (
                ("delays", delays, _pick(s, "scheduled delays")),
                ("Re s_dom", re_sdom, _pick(s, "s_dom there")),
                ("time constant", tc, _pick(s, "time constant")),
                ("distance to the nearest boundary", dist, _pick(s, "distance to the nearest")),
                ("safe jitter margin (samples)", jitter, _pick(s, "safe jitter margin")),
            ):
                if a is None and b is None:
                    continue
                b1 = (
                    None
                    if b is None
                    else (b.split(" + ")[0].split(" - ")[0] if label == "Re s_dom" else b)
                )
                if a != b1 and (a is None or b1 is None or not same(a, b1)):
                    problems.append(
                        f"recommendation {label}: {a!r} on page 1, {b!r} in the schedule section"
                    )
    # result.json: the recommendation is the chosen candidate's
    g = _chosen_candidate(r)
    if g is None:
        problems.append("result.json: no candidate holds the recommended gain")
    else:
        if g["K"] != d["K"] or g["scheduled_re_sdom"] != d["re_sdom"]:
            problems.append("result.json: the recommendation is not the chosen candidate's")
        if list(g["schedule"]["tau"]) != list(d["tau"]):
            problems.append("result.json: the recommended delays are not the chosen candidate's")


def _check_dominant_and_schedule(r, secs, problems):
    sched = r.get("schedule") or []
    sched = [sched] if isinstance(sched, dict) else sched
    printed_pairs = set()
    if "sec-schedule" in secs:
        for title, frag in blocks(secs["sec-schedule"]):
            ts = tables(frag)
            if not ts:
                continue
            s = _rows(ts[0])
            sd, sdom, tc = (
                _pick(s, "scheduled delays"),
                _pick(s, "s_dom there"),
                _pick(s, "time constant"),
            )
            if sd and sdom:
                printed_pairs.add((sd, sdom))
            if tc is not None and sdom is not None:
                _check_tc(f"schedule {title!r}", sdom, tc, problems)
            for e in sched:  # pockets: one numbering, checked against the map's geometry
                if e.get("title") != title or e.get("pocket") is None:
                    continue
                n = _pick(s, "pocket")
                text = _text(frag)
                said = re.findall(r"reaches pocket (\d+)", text)
                if n is None or int(n) != e["pocket"] + 1 or any(int(x) != int(n) for x in said):
                    problems.append(
                        f"schedule {title!r}: pocket {n!r} in its table, {said} in its text"
                    )
                    continue
                _check_pocket(r, e, int(n), secs, problems)
    if "sec-dominant" in secs:
        for title, frag in blocks(secs["sec-dominant"]):
            text = _text(frag)
            if "Best point found" in text:
                problems.append(f"dominant {title!r}: an unlabelled 'best point found'")
            lead = "The scheduled point from the inherent delays"
            m = re.search(
                re.escape(lead) + rf" \([^)]*\): (\(?[^s]*?\)?) \S+, s_dom = ({NUM} [-+] {NUM}i)",
                text,
            )
            if lead in text and m is None:
                problems.append(f"dominant {title!r}: the scheduled point cannot be read")
            elif m and (m.group(1).strip(), m.group(2)) not in printed_pairs:
                problems.append(
                    f"dominant {title!r}: scheduled point {m.groups()} is not the schedule "
                    "section's"
                )
            for t in tables(frag):
                if "roots" not in t["cls"]:
                    continue
                hdr = [h.split(" (")[0] for h in t["rows"][0]]
                for row in t["rows"][1:]:
                    c = dict(zip(hdr, row))
                    _check_tc(
                        f"dominant {title!r} {row[0]}", c["s_dom"], c["time constant"], problems
                    )


def _check_tc(where, sdom_cell, tc_cell, problems):
    re_ = _real(sdom_cell)
    if re_ >= 0:
        if tc_cell not in ("\u2014", ""):
            problems.append(f"{where}: a time constant {tc_cell} at Re s_dom = {re_} (not stable)")
    elif tc_cell in ("\u2014", "") or abs(float(numbers(tc_cell)[0]) * abs(re_) - 1) > TC_RTOL:
        problems.append(f"{where}: time constant {tc_cell}, 1/|Re s_dom| = {1 / abs(re_):.4g}")


def _check_pocket(r, entry, n, secs, problems):
    from shapely.geometry import Point, Polygon

    case = (r.get("cases") or {}).get(entry.get("case")) or {}
    mp = case.get("map") or {}
    tau = entry["scheduled"]
    if mp.get("pockets"):
        pk = mp["pockets"][n - 1]
        poly = Polygon(pk["polygon"], pk.get("holes") or [])
        if not poly.buffer(1e-9).covers(Point(tau)):
            problems.append(f"schedule {entry['title']!r}: {tau} is not in pocket {n} of the map")
        if "sec-maps" in secs:
            for title, frag in blocks(secs["sec-maps"]):
                if title != case.get("title"):
                    continue
                for t in tables(frag):
                    if "pockets" in t["cls"]:
                        row = t["rows"][n]
                        if row[0] != str(n) or not same_num(row[1], pk["area"]):
                            problems.append(f"maps {title!r}: pocket table row {n} is {row}")
    elif mp.get("stable_intervals"):
        a, b = mp["stable_intervals"][n - 1]
        if not a - 1e-12 <= tau[0] <= b + 1e-12:
            problems.append(f"schedule {entry['title']!r}: {tau} is not in interval {n} [{a}, {b}]")


SINGLE = re.compile(rf"\[\s*{NUM}\s*\]\s*(?:s|min|h|ms)\b|\(\+\[\d+\]|\[\s*[-+]?\d*\.\d+\s*\]")


def _check_single_values(text: str, where: str, problems):
    for m in SINGLE.finditer(text):
        problems.append(f"{where}: a single value printed as a list: {m.group(0)!r}")


def pdf_text(pdf_path) -> list[str]:
    """The text of each page of the PDF (pypdfium2), whitespace normalised."""
    import pypdfium2 as pdfium

    pdf = pdfium.PdfDocument(str(pdf_path))
    try:
        return [" ".join(pdf[i].get_textpage().get_text_range().split()) for i in range(len(pdf))]
    finally:
        pdf.close()


def consistency_problems(out_dir) -> list[str]:
    """What disagrees between the sections of the report in ``out_dir`` (module docstring)."""
    out_dir = Path(out_dir)
    r = json.loads((out_dir / "result.json").read_text())
    html = (out_dir / "report.html").read_text()
    secs = sections(html)
    problems: list[str] = []
    if "recommendation" in secs:
        _check_recommendation(r, secs, problems)
    _check_dominant_and_schedule(r, secs, problems)
    # the printed text: not the page's script nor its data blocks (JSON for the explorers)
    body = re.sub(r"<script\b.*?</script>", " ", html.split("<body>", 1)[-1], flags=re.S)
    _check_single_values(_text(body), "HTML", problems)
    pages = pdf_text(out_dir / "report.pdf")
    _check_single_values(" ".join(pages), "PDF", problems)
    # page 1 of the PDF prints the recommendation's table values as the HTML does
    if "recommendation" in secs and (r.get("recommendation") or {}).get("design"):
        main = next(t for t in tables(secs["recommendation"]) if "recommendation" in t["cls"])
        for row in main["rows"][1:]:
            if len(row) > 1 and re.fullmatch(rf"\(?{NUM}(, {NUM})*\)?", row[1]):
                if row[1] not in pages[0]:
                    problems.append(f"PDF page 1 lacks the recommendation's {row[0]}: {row[1]}")
    return problems


def assert_consistent(out_dir) -> None:
    """Fail with every disagreement between the report's sections."""
    problems = consistency_problems(out_dir)
    assert not problems, f"{out_dir}: " + "; ".join(problems)
