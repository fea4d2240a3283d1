"""A report's files written as one set: the previous set or the new one, never a mixture.

A report is several files in one folder: ``report.html``, ``report.pdf``, ``result.json``, the
figures, and :data:`MANIFEST`, which names them all with their sizes and SHA-256 digests. The
folder may hold other things (the candidate store of the run, a user's own files): those are
never touched, so the folder itself cannot be swapped. Instead:

1. **Staging.** The new set is made whole in a fresh folder inside the output folder,
   ``.report-<pid>-<random>/new/`` (inside, so that every later rename stays on the output's
   own file system whatever links lead to it), manifest included.
2. **Journal.** Every name the commit will touch -- the new set's, and the previous set's as
   its manifest names them -- is backed up into the staging folder's ``previous/`` (hard links,
   or copies where the file system has none), and ``journal.json`` lists them, with which of
   them existed. Until the journal exists nothing in the output folder has changed.
3. **Commit.** Each new file is renamed into place (the manifest last) and each file of the
   previous set that the new one lacks (a figure no longer drawn) is removed.
4. The staging folder is removed.

Any exception during the commit -- an I/O error, Ctrl-C, SIGTERM as the command line raises it
-- puts the journal's files back (:func:`roll_back`) before it propagates: the previous set is
what remains. A process killed outright (``kill -9``) leaves its staging folder and journal;
the next report into the folder rolls it back the same way (the command line looks for staging
folders of dead processes), so the previous set is what the next run starts from.

Names of the set are plain file names (no folder, no ``..``); a manifest naming anything else is
ignored as not this module's, so that a forged manifest cannot make a commit remove other
files.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import tempfile
from pathlib import Path

from .checks import ReportError

__all__ = [
    "MANIFEST",
    "STAGING",
    "REPORT_NAMES",
    "stage",
    "commit",
    "roll_back",
    "staging_folders",
    "read_manifest",
]

#: The manifest of a written set: ``{"files": {name: {"bytes": n, "sha256": hex}}}``.
MANIFEST = "manifest.json"
#: Staging folders: ``.report-<pid>-<random>`` inside the output folder.
STAGING = re.compile(r"^\.report-(\d+)-[^/]+$")
#: The names a report set has always had: replaced with the set even where no manifest of an
#: earlier run says so (a folder written before manifests existed).
REPORT_NAMES = ("report.html", "report.pdf", "result.json", MANIFEST)

_JOURNAL = "journal.json"
_PLAIN = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.+-]*$")


def _plain_name(name: str) -> bool:
    return isinstance(name, str) and bool(_PLAIN.match(name)) and ".." not in name


def stage(out_dir) -> Path:
    """A fresh staging folder inside ``out_dir`` (created); its ``new/`` takes the new set."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".report-{os.getpid()}-", dir=out_dir))
    (tmp / "new").mkdir()
    return tmp


def staging_folders(out_dir) -> list:
    """``(pid, folder)`` of every staging folder inside ``out_dir``."""
    try:
        entries = list(Path(out_dir).iterdir())
    except OSError:
        return []
    found = []
    for d in entries:
        mt = STAGING.match(d.name)
        if mt is not None and d.is_dir() and not d.is_symlink():
            found.append((int(mt.group(1)), d))
    return found


def read_manifest(out_dir) -> dict:
    """``{name: {"bytes", "sha256"}}`` of the set the manifest in ``out_dir`` names; {} if none
    (missing, unreadable, or not a manifest of plain file names)."""
    p = Path(out_dir) / MANIFEST
    try:
        if not p.is_file() or p.stat().st_size > 1_000_000:
            return {}
        files = json.loads(p.read_text(encoding="utf-8")).get("files")
    except (OSError, ValueError, AttributeError):
        return {}
    if not isinstance(files, dict) or not all(_plain_name(n) for n in files):
        return {}
    return files


def _digest(path: Path) -> dict:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return {"bytes": path.stat().st_size, "sha256": h.hexdigest()}


def _write_journal(tmp: Path, record: dict) -> None:
    part = tmp / f"{_JOURNAL}.part"
    with open(part, "w", encoding="utf-8") as f:
        json.dump(record, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(part, tmp / _JOURNAL)


def commit(tmp: Path, out_dir) -> list:
    """Move the set staged in ``tmp/new`` into ``out_dir`` as one set; return its names.

    The manifest is written here (into the staging folder, then moved in last). On any
    exception the previous set is put back and the exception propagates (an ``OSError`` as a
    :class:`~reports.checks.ReportError`); ``tmp`` is removed in every case.
    """
    out_dir = Path(out_dir)
    new_dir = tmp / "new"
    keep = False  # a roll-back that failed keeps its backups for the next run
    try:
        names = sorted(p.name for p in new_dir.iterdir() if p.name != MANIFEST)
        bad = [n for n in names if not _plain_name(n)]
        if bad:
            raise ReportError(f"report set: {bad[0]!r} is not a plain file name")
        manifest = {"files": {n: _digest(new_dir / n) for n in names}}
        (new_dir / MANIFEST).write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
        order = [*names, MANIFEST]  # the manifest last: it names a set that is all there
        previous = set(read_manifest(out_dir)) | set(REPORT_NAMES)
        touched = sorted(set(order) | {n for n in previous if (out_dir / n).is_file()})
        existed = [n for n in touched if os.path.lexists(out_dir / n)]
        backup = tmp / "previous"
        try:
            backup.mkdir()
            for n in existed:
                try:
                    os.link(out_dir / n, backup / n, follow_symlinks=False)
                except OSError:  # no hard links on this file system: copy instead
                    shutil.copy2(out_dir / n, backup / n, follow_symlinks=False)
            _write_journal(tmp, {"touched": touched, "existed": existed})
        except OSError as exc:  # nothing in out_dir has changed yet
            raise ReportError(f"could not back up the report in {out_dir}: {exc}") from exc
        try:
            for n in order:
                os.replace(new_dir / n, out_dir / n)
            for n in touched:
                if n not in order:
                    (out_dir / n).unlink(missing_ok=True)
        except BaseException as exc:
            keep = True
            roll_back(tmp, out_dir)
            keep = False
            if isinstance(exc, OSError):
                raise ReportError(f"could not move the report into {out_dir}: {exc}") from exc
            raise
        return order
    finally:
        if not keep:
            shutil.rmtree(tmp, ignore_errors=True)


def roll_back(tmp: Path, out_dir) -> bool:
    """Put back the set a commit staged in ``tmp`` was replacing; True if a journal was found.

    Idempotent: a file already put back is not there to move again. Without a journal the commit
    had not begun and ``out_dir`` is as it was.
    """
    out_dir = Path(out_dir)
    try:
        record = json.loads((tmp / _JOURNAL).read_text(encoding="utf-8"))
        touched, existed = list(record["touched"]), set(record["existed"])
    except (OSError, ValueError, KeyError, TypeError):
        return False
    for n in touched:
        if not _plain_name(n):
            continue
        if n in existed:
            b, dst = tmp / "previous" / n, out_dir / n
            if not os.path.lexists(b):
                continue  # put back already
            if os.path.lexists(dst) and os.path.samestat(os.lstat(dst), os.lstat(b)):
                continue  # never replaced: the backup is a hard link of the file in place
            os.replace(b, dst)
        else:
            (out_dir / n).unlink(missing_ok=True)
    return True
