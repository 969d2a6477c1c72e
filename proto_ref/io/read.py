"""Bounded reads: a file proto-ref reads is opened once, checked to be a
regular file, and read up to a size limit (``disasm /dev/zero`` is refused
at once instead of reading gigabytes).

The limits and their knobs (``PROTO_REF_MAX_<WHAT>_BYTES``) are in
``proto_ref.limits``; a refusal names the knob.
"""

from __future__ import annotations

import os
import stat

from .. import limits


def limit(what: str) -> int:
    """The byte limit for files of kind ``what`` (program, script, scenario, positions)."""
    return limits.limit(f"{what}_bytes")


def knob(what: str) -> str:
    return limits.knob(f"{what}_bytes")


class TooLarge(Exception):
    """A file over its limit (the caller turns it into its located error)."""

    def __init__(self, size: int, cap: int, what: str):
        super().__init__(f"larger than {cap} bytes ({'at least ' if size < 0 else ''}"
                         f"{abs(size)} bytes)")
        self.size, self.cap, self.what = size, cap, what
        self.hint = f"set {knob(what)} to raise the limit"


class NotRegular(Exception):
    def __init__(self, kind: str):
        super().__init__(f"it is {kind}, not a regular file")


def read_fd(fd: int, what: str) -> bytes:
    """All bytes of an open regular file, refusing one over the limit."""
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        from .write import _kind
        raise NotRegular(_kind(st.st_mode))
    cap = limit(what)
    if st.st_size > cap:
        raise TooLarge(st.st_size, cap, what)
    chunks, total = [], 0
    while True:               # the file may grow after the fstat
        b = os.read(fd, min(1 << 20, cap + 1 - total))
        if not b:
            break
        chunks.append(b)
        total += len(b)
        if total > cap:
            raise TooLarge(-total, cap, what)
    return b"".join(chunks)


def read_bytes(path, what: str) -> bytes:
    """Open ``path`` once (never blocking on a FIFO) and read it bounded.

    Raises OSError, ``NotRegular`` or ``TooLarge``.
    """
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        return read_fd(fd, what)
    finally:
        os.close(fd)
