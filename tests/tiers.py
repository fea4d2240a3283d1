"""Rewrite tests/slow_tests.txt from a measured run: the tests (those marked slow in their files
may be listed too, harmlessly) that took more than ``--over`` seconds, set-up included.

    python -m pytest -n 2 --dist loadscope -p no:cacheprovider --junitxml=/tmp/run.xml
    python tests/tiers.py /tmp/run.xml [--over 2.0]

The times are pytest's junit ``time`` per test (set-up, call and tear-down). A module fixture's
cost falls on the first test that uses it: after a rewrite, run ``make test-fast`` with
``--durations=20`` and add what moved.
"""

from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("junit", type=Path)
    p.add_argument("--over", type=float, default=2.0)
    a = p.parse_args(argv)
    rows = []
    for c in ET.parse(a.junit).iter("testcase"):
        nodeid = c.get("classname").replace(".", "/") + ".py::" + c.get("name")
        t = float(c.get("time") or 0.0)
        if t > a.over and c.find("skipped") is None:
            rows.append((nodeid, t))
    target = HERE / "slow_tests.txt"
    keep = [ln for ln in target.read_text(encoding="utf-8").splitlines() if ln.startswith("#")]
    body = [f"{t:6.1f}  {k}" for k, t in sorted(rows)]
    target.write_text("\n".join(keep + body) + "\n", encoding="utf-8")
    print(f"{len(rows)} tests over {a.over} s written to {target}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
