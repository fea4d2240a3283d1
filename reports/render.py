"""The design report: the report input and its figure files, rendered as HTML and PDF.

``reports`` only presents. :func:`write_report` takes the report input the pipeline built -- a
:class:`reports.schema.ReportInput`, or the plain-data (JSON-able) result dictionary it is made
from (the schema is documented there) -- and the figure files already written, and renders them
into ``report.html`` (one offline file: CSS inline, figures inlined as ``data:`` URIs, one
inline script of the package's own, :mod:`reports.interactive`, allowed by its hash; no other
script, no external font, link or fetch: a Content-Security-Policy forbids any) and
``report.pdf`` (WeasyPrint, from the very same HTML). It computes no number: every number shown
is read from the input and only formatted (4 significant digits unless stated,
:mod:`reports.format`). A section whose data is absent from the input is omitted, and the
report's contents list says which were omitted (:mod:`reports.view`).

Writing is atomic, and the report is written as a set (:mod:`reports.fileset`): both files,
and any other files of the set (``result.json``, the figures), are made in a fresh folder inside
``out_dir`` and moved into place together, with a manifest naming them moved last; on failure
or interruption the previous set is put back, and a :class:`~reports.checks.ReportError` says
why.
"""

from __future__ import annotations

import importlib.metadata
import logging
import shutil
from pathlib import Path

import jinja2
from markupsafe import Markup

from . import fileset
from .checks import ReportError
from .embed import FigureFiles
from .interactive import csp_source, explorers, json_block, script_source
from .format import fmt_complex, fmt_num, fmt_tau, given, paragraphs, verdict_word
from .schema import ReportInput
from .view import SECTIONS, build_view

# ReportError, SECTIONS, fmt_num and paragraphs are imported from here by callers and tests.
__all__ = [
    "write_report",
    "render_html",
    "write_pdf",
    "package_versions",
    "ReportError",
    "SECTIONS",
    "fmt_num",
    "paragraphs",
]

HERE = Path(__file__).resolve().parent
TEMPLATES = HERE / "templates"

DEFAULT_PACKAGES = (
    "delaysched",
    "numpy",
    "scipy",
    "control",
    "cvxpy",
    "clarabel",
    "casadi",
    "shapely",
    "matplotlib",
    "jinja2",
    "weasyprint",
    "dask",
)


def report_input(result) -> ReportInput:
    """The checked :class:`~reports.schema.ReportInput` of a result dict or a ``ReportInput``.

    A ``ReportInput`` made in code is checked as its plain data
    (:meth:`~reports.record.Record.to_dict`) would be, so both kinds meet the same checks.
    """
    if isinstance(result, ReportInput):
        result = result.to_dict()
    return ReportInput.from_dict(result)


def _environment() -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATES)),
        autoescape=True,
        undefined=jinja2.ChainableUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
    )
    env.filters.update(num=fmt_num, tau=fmt_tau, paragraphs=paragraphs, verdict=verdict_word)
    env.globals.update(cplx=fmt_complex)
    env.filters["json_block"] = json_block
    env.tests["given"] = given
    return env


def render_html(result: ReportInput | dict, figures=None, out_dir=None) -> tuple[str, dict]:
    """The report's HTML text and a summary ``{"sections", "omitted", "figures"}``.

    ``result`` is a :class:`~reports.schema.ReportInput` or its plain-data dict. ``figures``
    maps the names used in ``result`` to files; ``None`` resolves the names inside ``out_dir``.
    Raises :class:`~reports.checks.ReportError` naming the field at fault.
    """
    inp = report_input(result)
    if figures is None and out_dir is None:
        raise ReportError("figures: give the figure files, or out_dir to resolve names in")
    figs = FigureFiles(figures, Path(out_dir) if out_dir is not None else Path("."))
    view = build_view(inp, figs)
    css = (TEMPLATES / "report.css").read_text(encoding="utf-8")
    script, script_hash = script_source()
    grids = explorers(inp, view.get("delay_names"), view.get("u"))
    html = (
        _environment()
        .get_template("report.html.j2")
        .render(
            v=view,
            css=Markup(css),
            style_hash=csp_source(css),
            script=script,
            script_hash=script_hash,
            grids=grids,
        )
    )
    info = {
        "sections": [s["id"] for s in view["sections"]],
        "omitted": view["omitted"],
        "figures": [
            {"number": f.number, "name": f.name, "mime": f.mime, "where": f.where}
            for f in view["figures"]
        ],
    }
    return html, info


# ---------------------------------------------------------------- PDF and writing


def _data_only_fetcher(refused: list):
    """A WeasyPrint URL fetcher that serves ``data:`` URLs and refuses (and records) any other."""
    import weasyprint  # lazy: WeasyPrint takes about a second to import; only the PDF needs it

    if hasattr(weasyprint, "URLFetcher"):  # WeasyPrint >= 68: a fetcher class

        class DataOnly(weasyprint.URLFetcher):
            def fetch(self, url, headers=None):
                if not url.startswith("data:"):
                    refused.append(url)
                    raise ValueError(f"the report must not fetch {url}")
                return super().fetch(url, headers)

        return DataOnly(allowed_protocols=("data",), fail_on_errors=True)

    def fetch(url, *args, **kwargs):  # older WeasyPrint: a plain function
        if not url.startswith("data:"):
            refused.append(url)
            raise ValueError(f"the report must not fetch {url}")
        return weasyprint.default_url_fetcher(url, *args, **kwargs)

    return fetch


def write_pdf(html: str, path: Path) -> int:
    """Render ``html`` with WeasyPrint into ``path``; return the page count.

    Only ``data:`` URLs are served; an attempt to fetch anything else, or an error logged by
    WeasyPrint, is a :class:`~reports.checks.ReportError`.
    """
    import weasyprint  # lazy: WeasyPrint takes about a second to import; only the PDF needs it

    fatal = getattr(getattr(weasyprint, "urls", None), "FatalURLFetchingError", None)
    refused: list[str] = []
    errors: list[str] = []

    class _Collect(logging.Handler):
        def emit(self, record):
            if record.levelno >= logging.ERROR:
                errors.append(record.getMessage())

    handler = _Collect()
    logger = logging.getLogger("weasyprint")
    logger.addHandler(handler)
    try:
        doc = weasyprint.HTML(string=html, url_fetcher=_data_only_fetcher(refused)).render()
        doc.write_pdf(str(path))
    except BaseException as exc:
        if fatal is not None and isinstance(exc, fatal) or refused:
            raise ReportError(
                "PDF: the HTML refers to external resources: " + ", ".join(refused or [str(exc)])
            ) from None
        raise
    finally:
        logger.removeHandler(handler)
    if refused:
        raise ReportError(f"PDF: the HTML refers to external resources: {', '.join(refused)}")
    if errors:
        raise ReportError(f"PDF: WeasyPrint reported errors: {'; '.join(errors)}")
    return len(doc.pages)


def write_report(result: ReportInput | dict, out_dir, figures=None, *, also=None) -> dict:
    """Write ``report.html`` and ``report.pdf`` (and the files ``also`` names) into ``out_dir``
    as one set.

    Parameters
    ----------
    result : ReportInput or dict
        The report input, or its plain-data result dict (schema in :mod:`reports.schema`).
    out_dir : path
        The output folder (created if missing).
    figures : mapping of str to path, optional
        The files of the figure names used in ``result``; ``None`` takes the names as files in
        ``out_dir``.
    also : mapping of str to str, bytes or path, optional
        Other files of the set by name: text (written as UTF-8), bytes, or an existing file
        (moved into the set; copied where it is on another file system). The command line
        gives ``result.json`` and the figure files here.

    Returns
    -------
    dict
        ``{"html": path, "pdf": path, "pages": int, "sections": [id], "omitted": [heading],
        "figures": [{"number", "name", "mime", "where"}], "set": [name]}``.

    Raises
    ------
    ReportError
        Anything wrong with ``result`` or a figure, or a failed PDF or move; ``out_dir`` keeps
        its previous set.
    """
    out_dir = Path(out_dir)
    html, info = render_html(result, figures, out_dir)
    also = dict(also or {})
    for name in also:
        if name in ("report.html", "report.pdf", fileset.MANIFEST) or "/" in str(name):
            raise ReportError(f"also: {name!r} is not a name the set can take")
    tmp = fileset.stage(out_dir)  # the writer's pid in its name: a killed run's is recognised
    try:
        new = tmp / "new"
        (new / "report.html").write_text(html, encoding="utf-8")
        try:
            pages = write_pdf(html, new / "report.pdf")
        except ReportError:
            raise
        except Exception as exc:  # WeasyPrint raises many types; say which, keep the cause
            raise ReportError(f"PDF: WeasyPrint failed: {exc.__class__.__name__}: {exc}") from exc
        for name, content in also.items():
            dst = new / name
            try:
                if isinstance(content, str):
                    dst.write_text(content, encoding="utf-8")
                elif isinstance(content, bytes):
                    dst.write_bytes(content)
                else:
                    shutil.move(str(content), str(dst))
            except OSError as exc:
                raise ReportError(f"also.{name}: could not be put in the set: {exc}") from exc
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    names = fileset.commit(tmp, out_dir)
    return {
        "html": out_dir / "report.html",
        "pdf": out_dir / "report.pdf",
        "pages": pages,
        **info,
        "set": names,
    }


def package_versions(names=DEFAULT_PACKAGES) -> dict:
    """``{name: version}`` of installed distributions (for ``result["provenance"]["versions"]``)."""
    out = {}
    for n in names:
        try:
            out[n] = importlib.metadata.version(n)
        except importlib.metadata.PackageNotFoundError:
            out[n] = "not installed"
    return out
