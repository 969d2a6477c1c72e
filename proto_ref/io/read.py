"""Bounded reads: a file proto-ref reads is opened once, checked to be a
regular file, and read up to a size limit (``disasm /dev/zero`` is refused
at once instead of reading gigabytes).

A limit is a default here and the knob to raise it is an environment
variable, named in the refusal: ``PROTO_REF_MAX_<WHAT>_BYTES``.
"""

from __future__ import annotations

import os
import stat

LIMITS = {
    "program": 4 << 20,     # a .proto file (the library's largest is a few kB)
    "script": 16 << 20,     # a compiled script (a platform's memory is far less)
    "scenario": 4 << 20,    # a scenario or platform TOML
    "positions": 256 << 20,  # a positions CSV
}


def limit(what: str) -> int:
    """The byte limit for ``what``, raised by ``PROTO_REF_MAX_<WHAT>_BYTES``."""
    env = os.environ.get(knob(what))
    if env:
        try:
            return max(int(env), 0)
        except ValueError:
            pass
    return LIMITS[what]


def knob(what: str) -> str:
    return f"PROTO_REF_MAX_{what.upper()}_BYTES"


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
