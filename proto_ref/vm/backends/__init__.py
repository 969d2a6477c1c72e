"""Backends of the VM: interchangeable implementations of ``Machine``.

Every backend is a ``Machine`` (same constructor, ``step(RoundInput) ->
RoundOutput``, ``state``), so a driver (the kernel, the ideal shim) runs any
of them; they differ only in how a round is executed, never in its result:

* ``interp`` — the interpreting stack VM (``vm.machine``), one numpy
  operation per instruction; the reference the others are tested against;
* ``fused``  — the script translated once into one straight-line Python
  function over whole-batch arrays (``fused.py``), bit-identical to
  ``interp``; scripts it does not cover run on ``interp``;
* ``numba``  — ``fused`` with each min/max/any/all summary's edge work
  compiled by numba into one loop (``jit.py``; numba is a dependency,
  but an install without it still runs every other backend);
* ``auto``   — ``numba`` on batches of at least 2^15 edges (about 2,200
  devices at 15 neighbours) where numba is installed (kernels compiled on
  first use), else ``fused``; the interpreter where a trace is asked for.

``make_machine(script, rng, backend=...)`` builds one; ``BACKENDS`` names
the choices (for ``--backend``), ``available()`` those this install runs;
``backend=None`` means the process default, ``using(name)`` sets it for a
block (the CLI's ``--backend`` does, for the command it runs).
"""

from __future__ import annotations

import contextlib

from ...language.errors import ScenarioError

BACKENDS = ("auto", "interp", "fused", "numba")
DEFAULT = "auto"
_current = [DEFAULT]


def check(backend: str) -> str:
    """``backend`` if it names a backend, else a ScenarioError (key ``backend``)."""
    if backend not in BACKENDS:
        raise ScenarioError(f"unknown VM backend '{backend}': the backends are "
                            f"{', '.join(BACKENDS)}", key="backend")
    return backend


def default() -> str:
    """The backend ``backend=None`` stands for."""
    return _current[-1]


def set_default(backend: str) -> None:
    """``backend`` as the process default from now on (the test suite's
    ``PROTO_REF_TEST_BACKEND``); a ScenarioError if it names no backend."""
    _current[0] = check(backend)


@contextlib.contextmanager
def using(backend: str | None):
    """``backend`` as the default inside the block (None: unchanged)."""
    if backend is None:
        yield
        return
    _current.append(check(backend))
    try:
        yield
    finally:
        _current.pop()


# the batch size (edges) from which ``auto`` takes numba's kernels
# (``jit.AutoMachine.min_edges``; here, so that deciding needs no numba import)
AUTO_MIN_EDGES = 1 << 15


def have_numba() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


def available() -> tuple:
    """The concrete backends this install can run (the tests run each)."""
    return ("interp", "fused", "numba") if have_numba() else ("interp", "fused")


def machine_class(backend: str | None):
    """The ``Machine`` class of ``backend`` (None: the default)."""
    from ..machine import Machine

    backend = check(default() if backend is None else backend)
    if backend == "interp":
        return Machine
    if backend == "numba" or (backend == "auto" and have_numba()):
        from .jit import AutoMachine, JitMachine

        return JitMachine if backend == "numba" else AutoMachine
    from .fused import FusedMachine

    return FusedMachine


def make_machine(script, rng=None, *, backend: str | None = None, trace=None,
                 trace_out=None):
    """A machine for ``script`` on ``backend``; a traced machine interprets
    (the trace prints the interpreter's instructions)."""
    from ..machine import Machine

    cls = machine_class(backend)
    if trace:
        cls = Machine
    return cls(script, rng, trace=trace, trace_out=trace_out)


__all__ = ["BACKENDS", "DEFAULT", "available", "check", "default", "machine_class",
           "make_machine", "set_default", "using"]
