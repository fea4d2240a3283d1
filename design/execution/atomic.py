"""Atomic writes: a file appears whole or not at all.

The temporary file sits beside its target, so that the final ``os.replace`` is atomic, and
beside the *real* target: a path through symbolic links (a link to a file, or an output folder
that is a link to another file system) is resolved first, so the link stays a link, the file it
names is replaced, and the rename never crosses file systems. Where a rename cannot be done at
all (the target is itself a mount point, as a single bind-mounted file is) the whole output is
copied onto the target instead.

The temporary file's name carries the writing process's id, ``.<name>.tmp<pid>.<random>
<suffix>``. A process killed with ``kill -9`` cannot remove its temporary file; the next write
into the same folder removes every such file whose process is gone, so nothing is stranded for
long. An interrupt (Ctrl-C, or SIGTERM, which the command line turns into one) removes it at
once.

Special files. The command line refuses them as outputs before any work
(:func:`check_output_file`): a FIFO, a device, a socket, or a link to one, is not a place a
result can be written whole. ``-`` is the standard output, written as a stream, and so are
``/dev/stdout`` and its aliases (:data:`STDOUT_NAMES`): the command line reads them as ``-``
and nothing is renamed over them. Called from code, :func:`atomic_path` still never replaces
such a file: the output is made in a temporary folder and copied into it whole (as root, a
rename onto ``/dev/null`` would turn the machine's null device into an ordinary file).
"""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import stat
import tempfile
from contextlib import contextmanager
from pathlib import Path

from ctcr.errors import InputError

__all__ = [
    "atomic_path",
    "write_json",
    "write_text",
    "clean_stale",
    "process_alive",
    "special_kind",
    "check_output_file",
    "is_stdout",
    "STDOUT_NAMES",
]

_TEMP = re.compile(r"^\..+\.tmp(\d+)\.[^.]+")

#: Paths that name the standard output: written as the stream ``-`` is.
STDOUT_NAMES = ("-", "/dev/stdout", "/dev/fd/1", "/proc/self/fd/1")

_KINDS = (
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def is_stdout(path) -> bool:
    """Whether ``path`` names the standard output (``-``, ``/dev/stdout``, ...)."""
    return isinstance(path, str) and (path in STDOUT_NAMES or os.path.abspath(path) in STDOUT_NAMES)


def special_kind(path) -> str | None:
    """``"a FIFO"``, ``"a character device"``, ... when ``path`` is (or links to) a special
    file; None when it is missing, a regular file, a folder or a dangling link."""
    try:
        mode = os.stat(path).st_mode  # follows links: a link to a FIFO is a FIFO here
    except OSError:
        return None
    return next((kind for test, kind in _KINDS if test(mode)), None)


def check_output_file(path, field: str) -> None:
    """Refuse a special file (or a link to one) as an output, naming ``field``.

    Raises
    ------
    ctcr.errors.InputError
        ``field`` when ``path`` is a FIFO, a device or a socket, or a link to one.
    """
    kind = special_kind(path)
    if kind is not None:
        raise InputError(
            field,
            str(path),
            f"is {kind}; outputs are written to regular files ('-' for the standard output)",
        )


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


def _publish_mode(path) -> None:
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)  # mkstemp makes 0600; publish as a normal file


@contextmanager
def atomic_path(path, suffix: str | None = None):
    """Yield a temporary path beside ``path``; move it into place only if the block succeeds.

    ``path`` is resolved through symbolic links first (the module docstring says why); a
    special file is written through, never replaced.
    """
    path = Path(os.path.realpath(path))
    if special_kind(path) is not None:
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
    try:
        os.close(fd)
        yield Path(tmp)
        _publish_mode(tmp)
        try:
            os.replace(tmp, path)
        except OSError as exc:
            if exc.errno not in (errno.EXDEV, errno.EBUSY):
                raise
            # the target is a mount point of its own: no rename can reach it, copy onto it
            shutil.copyfile(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text(path, text: str):
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")


def write_json(path, data):
    write_text(path, json.dumps(data, indent=1, allow_nan=False) + "\n")
