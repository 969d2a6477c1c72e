"""Freed memory kept for reuse (glibc's allocator), for edge-sized temporaries.

A round allocates and frees edge-sized arrays (received values, ages,
every intermediate field of the program) many times. Above glibc's mmap
threshold (128 kB to start; 16,000 float edges) each is a fresh mapping
whose pages fault in on first touch, and freed heap tops are trimmed back
to the system: on a 10^4-device swarm a 640 kB array costs about three
times its gather in page faults. ``keep_freed_memory`` raises both
thresholds once per process so such arrays come from, and go back to,
the heap; arrays above 64 MB are still mapped. The process keeps up to
512 MB of freed memory instead of returning it.

The discrete path calls it when it builds a kernel (``engine.build_kernel``);
``PROTO_REF_MALLOC=system`` leaves the allocator as it is. Elsewhere than
glibc (macOS, musl) it does nothing.
"""

from __future__ import annotations

import ctypes
import os
import sys

M_TRIM_THRESHOLD = -1
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 64 << 20
TRIM_THRESHOLD = 512 << 20

_state = {"done": None}


def keep_freed_memory() -> bool:
    """Tune glibc's allocator for many short-lived large arrays (once); True
    if the process now runs with it."""
    if _state["done"] is not None:
        return _state["done"]
    ok = False
    if os.environ.get("PROTO_REF_MALLOC", "") != "system" and sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL("libc.so.6")
            mallopt = libc.mallopt
        except (OSError, AttributeError):
            mallopt = None
        if mallopt is not None:
            ok = (mallopt(M_MMAP_THRESHOLD, MMAP_THRESHOLD) == 1
                  and mallopt(M_TRIM_THRESHOLD, TRIM_THRESHOLD) == 1)
    _state["done"] = ok
    return ok
