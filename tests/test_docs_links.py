"""The README's and the docs' links resolve inside the repository, and nothing shipped points
outside it (docs/building.md)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"\]\(([^)\s]+)\)")


def test_markdown_links_resolve_inside_the_repository():
    bad = []
    for page in PAGES:
        for target in LINK.findall(page.read_text(encoding="utf-8")):
            if re.match(r"[a-z]+://", target) or target.startswith("#"):
                continue
            path = (page.parent / target.split("#", 1)[0]).resolve()
            if not path.exists() or ROOT not in path.parents:
                bad.append(f"{page.relative_to(ROOT)}: {target}")
    assert not bad, bad


def test_nothing_points_outside_the_repository():
    outside = ("../" + "shared", "DOMAIN" + ".md", "DESIGN" + ".md")
    files = [
        p
        for d in ("ctcr", "design", "problems", "reports", "docs", "tests")
        for p in (ROOT / d).rglob("*")
        if p.suffix in (".py", ".md", ".toml", ".j2") and "_build" not in p.parts
    ]
    files += [ROOT / "README.md", ROOT / "pyproject.toml"]
    hits = [
        f"{p.relative_to(ROOT)}: {s}"
        for p in files
        for s in outside
        if s in p.read_text(encoding="utf-8")
    ]
    assert not hits, hits
