"""Sphinx configuration for the delaysched documentation.

Build (from the repository root, with the ``docs`` extra installed)::

    python -m sphinx -W --keep-going -b html docs docs/_build/html

The API reference is generated from the docstrings at every build: :func:`_write_api_pages`
walks the four packages and writes one page per module into ``docs/api/`` (not kept in git),
so a new module appears without editing these files.
"""

from __future__ import annotations

import pkgutil
import re
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))

project = "delaysched"
author = "the delaysched authors"
copyright = "the delaysched authors"
release = "0.1.0"

extensions = [
    "myst_nb",  # MyST Markdown (myst-parser) and notebooks
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
]

source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
root_doc = "index"
exclude_patterns = ["_build", "README.md", "Thumbs.db", ".DS_Store", "jupyter_execute"]

# The notebook is shown as written, without outputs: the docs build runs no kernel. The test
# suite runs it (tests/test_notebook.py, nbclient with ipykernel) and checks what it shows.
nb_execution_mode = "off"

# MyST: $...$ and $$...$$ math, heading anchors for links such as theory.md#3-ctcr.
myst_enable_extensions = ["dollarmath", "amsmath", "deflist"]
myst_heading_anchors = 3

# numpydoc-style docstrings through napoleon; Google style is not used in this code base.
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False

# Every object is documented once, on the page of the module that defines it: packages
# re-export their public names in ``__all__``, so ``__all__`` is ignored and imported names
# are skipped (``ignore-module-all``). Private names (leading underscore) are never shown.
autodoc_default_options = {
    "members": True,
    "ignore-module-all": True,
    "show-inheritance": True,
}
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_preserve_defaults = True

html_theme = "alabaster"
html_title = "delaysched"
html_static_path: list[str] = []

PACKAGES = ("ctcr", "design", "problems", "reports")
API_DIR = HERE / "api"


def _modules(package: str) -> list[tuple[str, bool]]:
    """(name, is_package) for ``package`` and everything below it, without importing.

    ``__main__`` modules are left out: importing one runs the command line.
    """
    root = ROOT / package
    out = [(package, True)]
    for info in pkgutil.walk_packages([str(root)], prefix=package + "."):
        if info.name.rsplit(".", 1)[-1] == "__main__":
            continue
        out.append((info.name, info.ispkg))
    return sorted(out)


def _page(name: str, is_package: bool, children: list[str]) -> str:
    title = f"``{name}``"
    lines = [title, "=" * len(title), "", f".. automodule:: {name}", ""]
    if children:
        lines += [".. toctree::", "   :maxdepth: 1", ""]
        lines += [f"   {child}" for child in children]
        lines.append("")
    return "\n".join(lines)


def _write_api_pages() -> None:
    API_DIR.mkdir(exist_ok=True)
    wanted = {}
    for package in PACKAGES:
        mods = _modules(package)
        names = {n for n, _ in mods}
        for name, is_pkg in mods:
            children = (
                [n for n in sorted(names) if n.rsplit(".", 1)[0] == name and n != name]
                if is_pkg
                else []
            )
            wanted[f"{name}.rst"] = _page(name, is_pkg, children)
    for old in API_DIR.glob("*.rst"):
        if old.name not in wanted:
            old.unlink()
    for fname, text in wanted.items():
        path = API_DIR / fname
        if not path.exists() or path.read_text() != text:  # unchanged pages stay cached
            path.write_text(text)


_write_api_pages()


# The docstrings write mathematics as plain text, as help() shows it: |s|, ||A||, |Re lambda|.
# In reStructuredText a pair of bars is a substitution reference, so outside literal blocks and
# inline literals such bars are escaped before docutils sees them. Nothing else is changed.
_QUOTED = re.compile(r"(``.*?``|`[^`]*`)")


def _escape_segment(seg: str) -> str:
    if re.search(r"\|\S", seg) and re.search(r"\S\|", seg):
        return re.sub(r"(?<!\\)\|", r"\\|", seg)
    return seg


def _escape_bars(app, what, name, obj, options, lines) -> None:
    literal_indent = None  # indent of the paragraph that opened a :: block
    for i, line in enumerate(lines):
        stripped = line.strip()
        indent = len(line) - len(line.lstrip())
        if literal_indent is not None:
            if not stripped or indent > literal_indent:
                continue
            literal_indent = None
        if not stripped or stripped.startswith(">>>"):
            continue
        parts = _QUOTED.split(line)
        lines[i] = "".join(p if k % 2 else _escape_segment(p) for k, p in enumerate(parts))
        if stripped.endswith("::"):
            literal_indent = indent


def setup(app):
    # After napoleon (priority 500) has turned the numpydoc sections into fields.
    app.connect("autodoc-process-docstring", _escape_bars, priority=600)
