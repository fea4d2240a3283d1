"""Atomic writes: a file appears whole or not at all.

A target that exists and is neither a regular file nor a folder (``/dev/null``, ``/dev/stdout``,
a FIFO) is written through, never replaced: the whole output is made in a temporary folder and
then copied into it, so that a device is never renamed over (as root, a rename onto
``/dev/null`` would turn the machine's null device into an ordinary file).

The temporary file sits beside its target (so that the final ``os.replace`` is atomic) and its
name carries the writing process's id, ``.<name>.tmp<pid>.<random><suffix>``. A process killed
with ``kill -9`` cannot remove its temporary file; the next write into the same folder removes
every such file whose process is gone, so nothing is stranded for long.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

__all__ = ["atomic_path", "write_json", "write_text", "clean_stale", "process_alive"]

_TEMP = re.compile(r"^\..+\.tmp(\d+)\.[^.]+")


def process_alive(pid: int) -> bool:
    """Whether a process with this id exists (this machine)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def clean_stale(folder) -> int:
    """Remove the temporary files of dead writers in ``folder``; return how many."""
    n = 0
    try:
        names = os.listdir(folder)
    except OSError:
        return 0
    for name in names:
        mt = _TEMP.match(name)
        if mt is None or process_alive(int(mt.group(1))):
            continue
        try:
            os.unlink(os.path.join(folder, name))
            n += 1
        except OSError:
            pass
    return n


@contextmanager
def atomic_path(path, suffix: str | None = None):
    """Yield a temporary path beside ``path``; move it into place only if the block succeeds."""
    path = Path(path)
    if path.exists() and not (path.is_file() or path.is_dir()):
        with tempfile.TemporaryDirectory() as d:
            tmp = Path(d) / f"output{suffix or path.suffix}"
            yield tmp
            with open(tmp, "rb") as src, open(path, "wb") as dst:
                shutil.copyfileobj(src, dst)
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    clean_stale(path.parent)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.name}.tmp{os.getpid()}.", suffix=suffix or path.suffix, dir=path.parent
    )
    os.close(fd)
    try:
        yield Path(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; publish as a normal file
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text(path, text: str):
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_json(path, data):
    write_text(path, json.dumps(data, indent=1, allow_nan=False) + "\n")
