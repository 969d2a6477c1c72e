"""Running one independent part of a comparison beside the rest, on the
second core.

A compare's runs (the swarm, the reference on the mesh, on the refined
mesh, the settled references) each take their own seeded generator, so
they are independent: the refined reference can run in a forked child
while this process runs the swarm and the coarse reference, and the bits
are the same as one after the other. On Fig. 12 (1,000 devices, 200
rounds) the refined reference is ~40 % of the runs' time.

The child is a bare ``os.fork``: it inherits every module and array (no
pickling of the mesh or the program), computes, writes the pickled result
to a pipe and leaves by ``os._exit`` (no atexit handlers, no flush of
buffers the parent owns). It never prints. Anything that goes wrong in it
(an error of the program, a result that does not pickle, a killed child)
makes the parent run the same function itself, so the user sees exactly
the value or the located error a serial run gives.
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import threading
import warnings

# a part smaller than this (points x rounds) runs in this process: the fork
# and the pickled result cost more than the overlap saves (measured: a fork
# of a 370 MB compare process plus its 11 MB result, ~30 ms)
MIN_WORK = 200_000

_ENV = "PROTO_REF_JOBS"

# True in a forked child (its part must not draw progress)
IN_CHILD = False


def cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:
        return max(1, os.cpu_count() or 1)


def jobs_wanted(jobs) -> int:
    """The processes a compare may use: ``jobs``, else ``PROTO_REF_JOBS``,
    else the cores this process may run on."""
    if jobs is None:
        env = os.environ.get(_ENV, "").strip()
        jobs = int(env) if env.isdigit() else cores()
    return max(1, int(jobs))


def _only_progress_threads() -> bool:
    """No thread but this one and rich's display refresher: a fork with any
    other (a dask worker's, a notebook kernel's, a pool's watcher) could
    leave the child a lock held forever. The refresher only draws; the
    child never touches the terminal."""
    me = threading.current_thread()
    for t in threading.enumerate():
        if t is me:
            continue
        if type(t).__name__ != "_RefreshThread" or not type(t).__module__.startswith("rich"):
            return False
    return True


def can_fork() -> bool:
    return (sys.platform.startswith("linux") and hasattr(os, "fork")
            and _only_progress_threads())


class Beside:
    """``fn(*args)`` started in a forked child when ``jobs`` allow it and
    ``work`` is large enough; ``result()`` gives its value either way."""

    def __init__(self, fn, *args, jobs=None, work: int = 0):
        self._fn, self._args = fn, args
        self._pid = None
        self._read = None
        self.forked = False
        if jobs_wanted(jobs) < 2 or (jobs is None and work < MIN_WORK) or not can_fork():
            return
        self._start()

    def _start(self) -> None:
        r, w = os.pipe()
        parent = os.getpid()
        with warnings.catch_warnings():
            # Python 3.12+ warns of fork in a threaded process; the only
            # other thread is the progress display's (_only_progress_threads)
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
        if pid == 0:                                   # the child
            os.close(r)
            _child(w, self._fn, self._args, parent)    # never returns
        os.close(w)
        self._pid, self._read, self.forked = pid, r, True

    def result(self, here=None):
        """The value of ``fn(*args)``: the child's, or (no child, or it
        failed) computed here, after calling ``here()`` (a progress stage)."""
        if self.forked:
            ok, value = self._collect()
            if ok:
                return value
        # no child, or it failed: the same call here gives the user the same
        # value or the same located error as a serial run
        if here is not None:
            here()
        return self._fn(*self._args)

    def _collect(self):
        try:
            data = _read_all(self._read)
        finally:
            os.close(self._read)
            self._reap()
        try:
            status, value = pickle.loads(data)
        except Exception:   # noqa: BLE001 - a killed child or a torn pipe
            return False, None
        return status == "ok", value

    def cancel(self) -> None:
        """Stop the child (the parent is leaving on an error)."""
        if self._pid is None:
            return
        try:
            os.kill(self._pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.close(self._read)
        self._reap()

    def _reap(self) -> None:
        pid, self._pid = self._pid, None
        if pid is not None:
            try:
                os.waitpid(pid, 0)
            except ChildProcessError:
                pass


def _read_all(fd: int) -> bytes:
    chunks = []
    while True:
        b = os.read(fd, 1 << 20)
        if not b:
            return b"".join(chunks)
        chunks.append(b)


def _child(w: int, fn, args, parent: int) -> None:
    """Compute, send, leave: never returns, whatever happens."""
    global IN_CHILD
    IN_CHILD = True
    code = 0
    try:
        die_with_parent(parent)
        signal.signal(signal.SIGINT, signal.SIG_DFL)   # Ctrl-C ends it quietly
        try:
            data = pickle.dumps(("ok", fn(*args)), protocol=pickle.HIGHEST_PROTOCOL)
        except BaseException:   # noqa: BLE001 - the parent reruns it and reports
            data = pickle.dumps(("failed", None))
        with os.fdopen(w, "wb", closefd=True) as f:
            f.write(data)
    except BaseException:   # noqa: BLE001 - a closed pipe: the parent has gone
        code = 1
    finally:
        os._exit(code)


def die_with_parent(parent: int) -> None:
    """In a forked child, Linux: killed when the parent (pid ``parent``)
    dies, so a killed compare leaves no process computing for nobody (or
    waiting on a pipe another child still holds)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))   # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    if os.getppid() != parent:            # it died before the line above
        os._exit(0)


__all__ = ["Beside", "MIN_WORK", "can_fork", "cores", "die_with_parent", "jobs_wanted"]
