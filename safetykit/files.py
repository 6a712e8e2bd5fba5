"""The one door for every file safetykit reads: specs, site maps and their images, results
files (``compare``, ``load_results``) and checkpoint manifests.

Only a regular file is read, and at most ``cap + 1`` bytes of it, so nothing blocks or reads
without end: a folder, a FIFO (nobody writes: opening it would block), a socket or a device
(``/dev/zero`` never ends) is refused before a byte is read. The kind is checked with
``stat`` before the open and again on the open descriptor (the path may have been replaced
in between); the open does not block and does not make a terminal the controlling one. Each
refusal is a :class:`FileRefused` whose ``reason`` names the file's role (``what``) in the
user's terms, never its content; the caller turns it into its own error (a spec error
naming the file and key, a results-file error, ...).
"""

from __future__ import annotations

import errno
import os
import stat

SPECIAL_KINDS = (
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
)
FLAGS = (
    os.O_RDONLY
    | getattr(os, "O_NONBLOCK", 0)
    | getattr(os, "O_NOCTTY", 0)
    | getattr(os, "O_CLOEXEC", 0)
)


class FileRefused(Exception):
    """A file that was not read, and why (``reason``: one clause, e.g. ``"no such map
    file"``)."""

    def __init__(self, reason: str) -> None:
        self.reason = reason
        super().__init__(reason)


def size_text(nbytes: int) -> str:
    """``1 << 20`` -> ``"1 MiB"``; ``256 << 10`` -> ``"256 KiB"``."""
    for unit, shift in (("GiB", 30), ("MiB", 20), ("KiB", 10)):
        if nbytes >= 1 << shift and nbytes % (1 << shift) == 0:
            return f"{nbytes >> shift} {unit}"
    return f"{nbytes:,} bytes"


def read_capped(path: str | os.PathLike[str], cap: int, what: str) -> bytes:
    """The bytes of the regular file ``path``, at most ``cap`` of them.

    Raises
    ------
    FileRefused
        The path does not exist or is not a regular file, the file is larger than ``cap``
        bytes (also one that grows while it is read), or the system cannot read it.
    """
    try:
        _regular(os.stat(path).st_mode, what)
        with os.fdopen(os.open(path, FLAGS), "rb") as handle:
            info = os.fstat(handle.fileno())
            _regular(info.st_mode, what)  # replaced since the stat?
            if info.st_size > cap:
                raise FileRefused(f"the {what} is larger than {size_text(cap)}")
            raw = handle.read(cap + 1)
    except OSError as exc:
        raise FileRefused(os_reason(exc, what)) from None
    if len(raw) > cap:  # grew since the stat
        raise FileRefused(f"the {what} is larger than {size_text(cap)}")
    return raw


def _regular(mode: int, what: str) -> None:
    if stat.S_ISDIR(mode):
        raise FileRefused(f"is a folder, not a {what}")
    for is_kind, kind in SPECIAL_KINDS:
        if is_kind(mode):
            raise FileRefused(f"is {kind}, not a regular {what}")
    if not stat.S_ISREG(mode):
        raise FileRefused(f"is not a regular {what}")


def os_reason(exc: OSError, what: str) -> str:
    """What an OS error on the path means, in the user's terms."""
    if exc.errno == errno.ENOENT:
        return f"no such {what}"
    if exc.errno == errno.ENOTDIR:
        return f"no such {what} (a part of the path is a file, not a folder)"
    if exc.errno == errno.EISDIR:
        return f"is a folder, not a {what}"
    return f"cannot read the {what}: {exc.strerror or type(exc).__name__}"
