"""The PDF report's page layout, measured from the PDF itself (pypdfium2).

:func:`layout_problems` reads a report's PDF, takes each page's text lines and image boxes
inside the page's content area (the page less the ``@page`` margins of ``report.css``, where the
running header and the page number sit), and finds what the report's HTML names as headings
(``h1``-``h4``, with a ``p.meta`` or ``p.subtitle`` line right after one), table captions
(``p.tcap``) and figure captions (``figcaption``). It reports:

- a page other than the last less than a quarter full: the content from the top of the
  content area down to the lowest line or image covers less than 25 % of its height;
- a heading or a table caption as the last thing on a page (what it introduces is on the next);
- a figure caption without its figure above it on the same page.

A figure caption is printed below its figure, so it may end a page when its figure is above it.
The checker runs on every report the tests build (the fixtures of ``tests/test_report.py``,
``tests/test_any_report.py`` and ``tests/test_main_job.py`` call :func:`assert_layout`); the
tests here check the checker on small PDFs made for the purpose.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from html.parser import HTMLParser
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CSS = ROOT / "reports" / "templates" / "report.css"

#: A page other than the last is at least this full (fraction of the content area's height).
MIN_FILL = 0.25
#: A figure caption's lines start at most this far (pt) below the bottom of its figure: the
#: caption's top margin (1 mm) and up to four caption lines of 8.5 pt type at 1.4 line height.
CAPTION_GAP_PT = 60.0
#: A drawn path taller than this (pt) is part of a figure; table borders and the rule under a
#: section heading are hairlines of about 1 pt.
MIN_STROKE_PT = 3.0
#: Two text boxes belong to one line when their vertical extents overlap by half the smaller.
LINE_OVERLAP = 0.5
#: A line is part of a heading or caption when its text is inside that text and at least this
#: long (or the whole of it): short table cells ("1", "Re s_dom") must not match by accident.
MIN_MATCH = 12

_MM = 72.0 / 25.4


def page_margins(css: Path = CSS) -> tuple[float, float, float, float]:
    """The ``@page`` margins (top, right, bottom, left) of ``css`` in pt."""
    text = css.read_text(encoding="utf-8")
    m = re.search(r"@page\s*\{[^}]*?margin:\s*([^;]+);", text, re.S)
    assert m, f"no @page margin in {css}"
    vals = [float(v[:-2]) * _MM for v in m.group(1).split()]
    top, right, bottom, left = (vals * 4)[:4] if len(vals) == 1 else (vals + vals[:2])[:4]
    return top, right, bottom, left


def _norm(s: str) -> str:
    return " ".join(s.replace("\u00ad", "").split())


class _Marked(HTMLParser):
    """The texts of the headings, table captions and figure captions of a report's HTML."""

    KINDS = {"h1": "heading", "h2": "heading", "h3": "heading", "h4": "heading"}

    def __init__(self):
        super().__init__()
        self.found: list[tuple[str, str]] = []  # (kind, text)
        self._stack: list[tuple[str, str, list]] = []  # (tag, kind, text parts)
        self._after_heading = False  # the last element closed was a heading

    def handle_starttag(self, tag, attrs):
        cls = (dict(attrs).get("class") or "").split()
        kind = self.KINDS.get(tag)
        if tag == "figcaption":
            kind = "figure caption"
        elif tag == "p" and "tcap" in cls:
            kind = "table caption"
        elif tag == "p" and {"meta", "subtitle"} & set(cls) and self._after_heading:
            kind = "heading"  # a heading's one-line subtitle belongs to the heading
        if not self._stack:
            self._after_heading = False
        if kind is not None:
            self._stack.append((tag, kind, []))

    def handle_endtag(self, tag):
        if self._stack and self._stack[-1][0] == tag:
            _, kind, parts = self._stack.pop()
            text = _norm("".join(parts))
            if text:
                self.found.append((kind, text))
            self._after_heading = kind == "heading" and not self._stack

    def handle_data(self, data):
        for _, _, parts in self._stack:
            parts.append(data)


def marked_texts(html: str) -> list[tuple[str, str]]:
    """``[(kind, text)]`` of the HTML's headings, table captions and figure captions."""
    p = _Marked()
    p.feed(html)
    return p.found


@dataclass
class Line:
    """One line of text on a page: its box (pt, origin bottom left) and its text."""

    bottom: float
    top: float
    text: str


@dataclass
class Page:
    """What a page holds inside its content area."""

    number: int  #: from 1
    lines: list[Line]  #: top to bottom
    images: list[tuple[float, float]]  #: (bottom, top) of each image, form or figure path
    area: tuple[float, float]  #: (bottom, top) of the content area

    @property
    def fill(self) -> float:
        """The fraction of the content area's height from its top to the lowest content."""
        lows = [ln.bottom for ln in self.lines] + [b for b, _ in self.images]
        if not lows:
            return 0.0
        lo, hi = self.area
        return (hi - max(lo, min(lows))) / (hi - lo)


def _lines(textpage, lo: float, hi: float) -> list[Line]:
    boxes = []
    for i in range(textpage.count_rects()):
        left, bottom, right, top = textpage.get_rect(i)
        if bottom >= lo - 1 and top <= hi + 1:  # inside the content area
            boxes.append((bottom, top, left, textpage.get_text_bounded(left, bottom, right, top)))
    lines: list[list] = []
    for b in sorted(boxes, key=lambda x: -x[1]):
        for ln in lines:
            overlap = min(ln[1], b[1]) - max(ln[0], b[0])
            if overlap >= LINE_OVERLAP * min(ln[1] - ln[0], b[1] - b[0]):
                ln[0], ln[1] = min(ln[0], b[0]), max(ln[1], b[1])
                ln[2].append((b[2], b[3]))
                break
        else:
            lines.append([b[0], b[1], [(b[2], b[3])]])
    out = [
        Line(bottom, top, _norm(" ".join(t for _, t in sorted(parts))))
        for bottom, top, parts in lines
    ]
    return sorted((ln for ln in out if ln.text), key=lambda ln: -ln.top)


def read_pages(pdf_path, css: Path = CSS) -> list[Page]:
    """The pages of the PDF at ``pdf_path``, their text lines and image boxes in the content
    area (the page less the ``@page`` margins of ``css``)."""
    import pypdfium2 as pdfium
    import pypdfium2.raw as raw

    top_m, _, bottom_m, _ = page_margins(css)
    pdf = pdfium.PdfDocument(str(pdf_path))
    pages = []
    try:
        for i in range(len(pdf)):
            page = pdf[i]
            h = page.get_size()[1]
            lo, hi = bottom_m, h - top_m
            images = []
            for o in page.get_objects(max_depth=0):
                _, b, _, t = o.get_bounds()
                if o.type in (raw.FPDF_PAGEOBJ_IMAGE, raw.FPDF_PAGEOBJ_FORM) or (
                    # a vector figure's strokes and fills (an SVG is drawn as paths); not the
                    # page's background, nor the hairlines of table borders and rules
                    o.type == raw.FPDF_PAGEOBJ_PATH and MIN_STROKE_PT < t - b < 0.9 * (hi - lo)
                ):
                    images.append((b, t))
            images = [(b, t) for b, t in images if t > lo and b < hi]
            pages.append(Page(i + 1, _lines(page.get_textpage(), lo, hi), images, (lo, hi)))
    finally:
        pdf.close()
    return pages


def _kind(line: Line, marked) -> tuple[str, str] | None:
    """(kind, text) of the heading or caption the line is part of; None for other text."""
    for kind, text in marked:
        if line.text == text or (len(line.text) >= MIN_MATCH and line.text in text):
            return kind, text
    return None


def layout_problems(pdf_path, html_path=None, css: Path = CSS) -> list[str]:
    """What is wrong with the PDF's page layout (module docstring); ``[]`` when nothing is.

    ``html_path`` is the HTML the PDF was made from (default: ``report.html`` beside it).
    """
    pdf_path = Path(pdf_path)
    html = Path(html_path or pdf_path.with_name("report.html")).read_text(encoding="utf-8")
    marked = marked_texts(html)
    pages = read_pages(pdf_path, css)
    out = []
    for pg in pages:
        last = pg is pages[-1]
        if not last and pg.fill < MIN_FILL:
            out.append(f"page {pg.number} is {pg.fill:.0%} full (less than {MIN_FILL:.0%})")
        seen = set()
        for ln in pg.lines:  # top to bottom: a caption's first line on the page comes first
            k = _kind(ln, marked)
            if k is None or k[0] != "figure caption" or k in seen or not k[1].startswith(ln.text):
                continue  # not the first line of a figure caption ("Figure n. ...")
            seen.add(k)
            if not any(b >= ln.top - 2 and b - ln.top <= CAPTION_GAP_PT for b, _ in pg.images):
                out.append(f"page {pg.number}: figure caption {k[1][:60]!r} without its figure")
        if last or not pg.lines:
            continue
        low = pg.lines[-1]
        if any(t <= low.bottom + 1 for _, t in pg.images):
            continue  # a figure below the last line is the last thing (not a heading's rule,
            # whose box surrounds the heading's own line)
        k = _kind(low, marked)
        if k is not None and k[0] in ("heading", "table caption"):
            out.append(f"page {pg.number} ends with the {k[0]} {k[1][:60]!r}")
    return sorted(set(out), key=out.index)


def assert_layout(pdf_path, html_path=None) -> None:
    """Fail with every layout problem of the report PDF at ``pdf_path`` (see
    :func:`layout_problems`)."""
    problems = layout_problems(pdf_path, html_path)
    assert not problems, f"{pdf_path}: " + "; ".join(problems)


# ---------------------------------------------------------------- the checker itself


def _pdf(tmp_path, body: str) -> Path:
    """A PDF of ``body`` in the report's stylesheet (WeasyPrint), beside its HTML."""
    import weasyprint

    css = CSS.read_text(encoding="utf-8")
    html = f"<!DOCTYPE html><html><head><style>{css}</style></head><body>{body}</body></html>"
    (tmp_path / "report.html").write_text(html, encoding="utf-8")
    weasyprint.HTML(string=html).write_pdf(str(tmp_path / "report.pdf"))
    return tmp_path / "report.pdf"


def _filler(n: int) -> str:
    return "".join(f"<p>Filler paragraph {k} of the page, plain text.</p>" for k in range(n))


def test_a_heading_at_the_foot_of_a_page_is_found(tmp_path):
    """A heading forced to the foot of a page (what follows it breaks to the next page) is
    reported; the stylesheet's own rule for headings is overridden to make it happen."""
    body = (
        _filler(52)
        + '<h2 style="break-after: page; page-break-after: always">Lonely heading here</h2>'
        + _filler(40)
    )
    problems = layout_problems(_pdf(tmp_path, body))
    assert any("ends with the heading 'Lonely heading here'" in p for p in problems), problems


def test_a_nearly_empty_page_is_found_and_the_last_page_is_exempt(tmp_path):
    body = (
        _filler(3)
        + '<p style="break-after: page">short page ends here</p>'
        + _filler(38)  # a page of 10 pt lines: about 38 paragraphs of one line
        + '<p style="break-before: page">the last page may be short</p>'
    )
    pages = read_pages(_pdf(tmp_path, body))
    assert len(pages) == 3
    # three lines of 10 pt at 1.4 line height and their margins: about 6 % of the page
    assert pages[0].fill < 0.1 and pages[1].fill > 0.9 and pages[2].fill < 0.1
    problems = layout_problems(tmp_path / "report.pdf")
    assert problems == [f"page 1 is {pages[0].fill:.0%} full (less than 25%)"]


def test_a_caption_torn_from_its_table_is_found_and_a_figure_caption_may_end_a_page(tmp_path):
    from PIL import Image

    import base64
    import io

    buf = io.BytesIO()
    Image.new("RGB", (400, 200), "gray").save(buf, format="PNG")
    uri = "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()
    fig = (
        f'<figure class="fig"><img src="{uri}" style="width: 120mm">'
        "<figcaption>Figure 1. A grey rectangle drawn for the test</figcaption></figure>"
    )
    torn = (
        '<p class="tcap" style="break-after: page; page-break-after: always">'
        "Table of the torn caption</p><table><tr><td>1</td></tr></table>"
    )
    layout_ok = _filler(30) + fig + _filler(60)
    assert layout_problems(_pdf(tmp_path, layout_ok)) == []
    problems = layout_problems(_pdf(tmp_path, _filler(52) + torn + _filler(10)))
    assert any("ends with the table caption 'Table of the torn caption'" in p for p in problems)
