"""A report's figures drawn in a process of their own, started with the command.

matplotlib's import is about a third of a second, and drawing and encoding
a compare's figures about half a second more; none of it needs the run
until its end. A ``FigureWorker`` is forked as ``proto-ref compare`` sets
its run up: on the second core, while the parent reads the program and
builds the meshes, the child imports matplotlib; then it sleeps through the
run. After the run it is sent the report's JSON
document and arrays, draws and encodes the PNGs while the parent prints the
summary and makes the JSON and the per-device table, and sends the bytes
back.

The child draws with the same code (``Report.png_figures``) on the same
data, so the bytes are the same as drawn in the parent. Any failure (no
fork on this platform, the child gone, an error while drawing) gives
``None`` and the caller draws the figures itself. Linux only (fork after
numpy's import is not safe everywhere: macOS' Accelerate), two cores or
more, and off with ``PROTO_REF_FIGURE_WORKER=0`` or ``PROTO_REF_JOBS=1``.
"""

from __future__ import annotations

import os
import pickle
import select
import signal
import struct
import sys
import threading
import time
import warnings

# PROTO_REF_FIGURE_WORKER=0: draw in the process itself, as before
ENV = "PROTO_REF_FIGURE_WORKER"

_LEN = struct.Struct("<Q")

# the warnings registries of the places the child's warnings came from
_REGISTRIES: dict = {}

# how long the parent waits for the child's figures with nothing arriving
# before it draws them itself (the child drawing takes about a second)
PATIENCE_S = 120.0


class FigureWorker:
    """The forked child that draws a report's figures (see the module)."""

    def __init__(self, pid: int, requests: int, replies: int):
        self.pid = pid
        self._requests = requests        # parent -> child
        self._replies = replies          # child -> parent
        self._sent = False
        self._answered = False
        self._heard = False               # a whole reply came: the child is ending
        self._sender: threading.Thread | None = None

    # ------------------------------------------------------------ parent
    @classmethod
    def start(cls) -> FigureWorker | None:
        """Fork the child; None where it is not wanted (``wanted``) or the
        fork fails."""
        if not wanted():
            return None
        req_r, req_w = os.pipe()
        rep_r, rep_w = os.pipe()
        parent = os.getpid()
        try:
            pid = os.fork()
        except OSError:
            for fd in (req_r, req_w, rep_r, rep_w):
                os.close(fd)
            return None
        if pid == 0:                      # the child never returns from here
            os.close(req_w)
            os.close(rep_r)
            _child(req_r, rep_w, parent)
        os.close(req_r)
        os.close(rep_w)
        return cls(pid, req_w, rep_r)

    def submit(self, data: dict, arrays: dict) -> bool:
        """Send the report's document and arrays (False if they do not
        pickle). A thread writes them: more than a pipe holds would block
        until the child, maybe still warming up, reads."""
        if self._sent:
            return False
        self._sent = True
        try:
            payload = pickle.dumps((data, arrays), pickle.HIGHEST_PROTOCOL)
        except (pickle.PicklingError, TypeError, AttributeError):
            return False
        fd, self._requests = self._requests, -1

        def send():
            try:
                _send(fd, payload)
            except OSError:
                pass                      # the child is gone: result() says None
            finally:
                os.close(fd)

        self._sender = threading.Thread(target=send, name="figure-worker-send", daemon=True)
        self._sender.start()
        return True

    def result(self) -> dict | None:
        """The figures as name -> PNG bytes, or None (the caller draws them)."""
        if self._sender is None or self._answered:
            return None
        self._answered = True
        try:
            payload = _receive(self._replies, PATIENCE_S)
            self._heard = payload is not None
            status, value, caught = pickle.loads(payload) if payload is not None \
                else (None, None, ())
        except (OSError, pickle.UnpicklingError, EOFError, ValueError, TypeError):
            return None
        if status != "ok" or not isinstance(value, dict):
            return None
        for message, category, filename, lineno in caught:
            # as if drawn here: the parent's filters, once per place
            warnings.warn_explicit(message, category, filename, lineno,
                                   registry=_REGISTRIES.setdefault(filename, {}))
        return value

    def close(self) -> None:
        """End the child (killed unless it answered) and reap it."""
        for attr in ("_requests", "_replies"):
            fd = getattr(self, attr)
            if fd >= 0:
                os.close(fd)
                setattr(self, attr, -1)
        if self.pid is None:
            return
        if not self._heard:
            try:
                os.kill(self.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        try:
            os.waitpid(self.pid, 0)
        except ChildProcessError:
            pass
        self.pid = None
        if self._sender is not None:
            self._sender.join()           # ended by the child's end (EPIPE) if not before

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def start() -> FigureWorker | None:
    """``FigureWorker.start()``."""
    return FigureWorker.start()


def wanted() -> bool:
    """Linux with fork, a second core to run on, and not switched off
    (``PROTO_REF_FIGURE_WORKER=0``, or ``PROTO_REF_JOBS=1``: one process)."""
    if os.environ.get(ENV, "1").strip() == "0" or \
            os.environ.get("PROTO_REF_JOBS", "").strip() == "1":
        return False
    if not sys.platform.startswith("linux") or not hasattr(os, "fork"):
        return False
    try:
        return len(os.sched_getaffinity(0)) >= 2
    except (AttributeError, OSError):
        return (os.cpu_count() or 1) >= 2


# ------------------------------------------------------------ the child
def _child(requests: int, replies: int, parent: int) -> None:
    """Import, wait for one report, draw it, answer, exit."""
    code = 0
    try:
        # Ctrl-C is the parent's to handle: it kills and reaps us
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        from ..compare.beside import die_with_parent

        die_with_parent(parent)
        # the child prints nothing: its warnings go back to the parent
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                _warm_up()
            except Exception:
                pass                      # the drawing itself will say what is wrong
            payload = _receive(requests, None)
            if payload is None:           # the parent went on without us
                return
            try:
                from ..compare.report import Report

                data, arrays = pickle.loads(payload)
                pngs = Report(data=data, arrays=arrays).png_figures()
                reply = ("ok", pngs, [(str(w.message), w.category, w.filename, w.lineno)
                                      for w in caught])
            except Exception as e:        # the parent draws them and meets it itself
                reply = ("error", f"{type(e).__name__}: {e}", [])
        _send(replies, pickle.dumps(reply, pickle.HIGHEST_PROTOCOL))
    except BaseException:
        code = 1
    finally:
        os._exit(code)                    # never the parent's cleanup, atexit or buffers


def _warm_up() -> None:
    """matplotlib's import, the part of the work that needs no data. (Tiny
    throw-away figures drawn here as well took a third of a second and saved
    the real ones nothing.)"""
    from . import figures  # noqa: F401


# ------------------------------------------------------------ framing
def _send(fd: int, payload: bytes) -> None:
    view = memoryview(_LEN.pack(len(payload)) + payload)
    while view:
        view = view[os.write(fd, view):]


def _receive(fd: int, patience: float | None) -> bytes | None:
    """One length-prefixed message; None at end of file, or when nothing
    arrives for ``patience`` seconds."""
    head = _read_exactly(fd, _LEN.size, patience)
    if head is None:
        return None
    return _read_exactly(fd, _LEN.unpack(head)[0], patience)


def _read_exactly(fd: int, n: int, patience: float | None) -> bytes | None:
    chunks, got = [], 0
    while got < n:
        if patience is not None:
            deadline = time.monotonic() + patience
            while True:
                try:
                    ready, _, _ = select.select([fd], [], [], max(0.0, deadline -
                                                                  time.monotonic()))
                    break
                except InterruptedError:
                    continue
            if not ready:
                return None
        chunk = os.read(fd, min(n - got, 1 << 20))
        if not chunk:
            return None
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)
