"""Hand-written executors: kernel tests that do not need the compiler or VM.

Each implements ``step(batch) -> RoundOutput`` with the same contract as
the VM: feedback state through ``read_state``/``write_state``, neighbour
values through ``received`` (the self edge uses the current value).
"""

import numpy as np

from proto_ref.runtime import RoundOutput


def hood_min(values, valid, indptr):
    v = np.where(valid, values, np.inf)
    out = np.full(len(indptr) - 1, np.inf)
    nonempty = np.diff(indptr) > 0
    out[nonempty] = np.minimum.reduceat(v, indptr[:-1][nonempty])
    return out


class Gradient:
    """``(rep d inf (mux src 0 (min-hood (+ (nbr d) (nbr-range)))))`` with src = device 0
    (or the devices reading sensor ``sense 1``)."""

    def __init__(self, sources=(0,), use_sensor=False):
        self.sources = np.asarray(sources)
        self.use_sensor = use_sensor

    def step(self, batch):
        n, hood = batch.n, batch.hood
        if self.use_sensor:
            src = np.asarray(batch.sensors("sense", (np.ones(n),))) > 0
        else:
            src = np.isin(batch.rows, self.sources)
        prev, ok = batch.read_state("d")
        d_now = np.where(ok, prev, np.inf) if prev is not None else np.full(n, np.inf)
        got = batch.received("x")
        e_val = d_now[hood.src].copy()
        e_ok = hood.is_self.copy()
        if got is not None:
            vals, valid = got
            e_val = np.where(hood.is_self, e_val, vals)
            e_ok |= valid
        cand = e_val + hood.range
        new = np.where(src, 0.0, hood_min(cand, e_ok, hood.indptr))
        batch.write_state("d", new)
        return RoundOutput(value=new, exports={"x": (d_now, np.ones(n, bool))})


class Mover:
    """``(mov (tup vx vy))``: a constant velocity, and the x coordinate as value."""

    def __init__(self, v=(0.1, 0.0)):
        self.v = v

    def step(self, batch):
        n = batch.n
        coord = batch.sensors("coord", ())
        vel = tuple(np.full(n, c) for c in self.v)
        return RoundOutput(value=coord[0], actuators={"mov": (vel, np.ones(n, bool))})


class Counter:
    """Counts its own executions and exports the count (for scheduling tests)."""

    def step(self, batch):
        prev, ok = batch.read_state("c")
        c = np.where(ok, prev, 0.0) + 1 if prev is not None else np.ones(batch.n)
        batch.write_state("c", c)
        got = batch.received("c")
        heard = np.zeros(batch.n)
        if got is not None:
            np.add.at(heard, batch.hood.src, got[1].astype(float))
        return RoundOutput(value=(c, heard, batch.dt.copy()), exports={"c": (c, np.ones(batch.n, bool))})


def python_loops(monkeypatch):
    """Every compiled delivery loop of ``kernel.compiled`` replaced by its
    plain-Python twin (``name_py``): a test that forces the compiled path on
    runs as it would where numba is, without needing numba."""
    from proto_ref.kernel import compiled

    for name in compiled.__all__:
        twin = getattr(compiled, name + "_py", None)
        if twin is not None:
            monkeypatch.setattr(compiled, name, twin)


def next_due(clocks):
    """One instant of ``clocks`` driven as the kernel drives them: the next
    instant, its due broadcasts (sent) and its due firings, or None when no
    instant is left. The caller fires the devices."""
    t = clocks.next_instant()
    if not np.isfinite(t):
        return None
    send = clocks.due_send(t)
    if len(send):
        clocks.sent(send)
    return t, send, clocks.due_fire(t)
