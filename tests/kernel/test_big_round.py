"""A large synchronous round (many blocks of edges, topology.BLOCK_EDGES):
what it keeps or skips between blocks and rounds gives the general path's
bits. Blocks are made small here (``many_blocks``) so a small swarm runs
as a 10^6 one does."""

import numpy as np
import pytest

from proto_ref.kernel import kernel as K
from proto_ref.kernel import store as S
from proto_ref.kernel import topology
from proto_ref.kernel.engine import build_kernel
from proto_ref.language.loader import parse
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment

PROGRAM = "(+ (distance-to (sense 1)) (hood-radius))"


def _kernel(program=PROGRAM, n=90, platform="ideal", seed=3, backend=None):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 4, (n, 2))
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
    return build_kernel(parse(program), Medium.from_points(pos, 1.0, weights="mit"),
                        environment=env, rng=np.random.default_rng(seed), platform=platform,
                        backend=backend)


@pytest.fixture
def many_blocks(monkeypatch):
    monkeypatch.setattr(topology.block_bounds, "__defaults__", (60,))


def _values(trace):
    return [np.asarray(r.value).tobytes() for r in trace.rounds]


def test_each_block_reads_its_static_sensors_once(many_blocks, monkeypatch):
    k = _kernel()
    reads = []
    raw = K.Kernel._sense_raw
    monkeypatch.setattr(K.Kernel, "_sense_raw",
                        lambda self, *a: reads.append((a[0], len(a[2]))) or raw(self, *a))
    got = _values(k.run(6))
    blocks = len(k._kept_hoods[5])
    assert blocks > 4
    # the first round's readings only: each block's kept by its own rows
    assert sorted(reads) == sorted((name, len(sub.rows)) for sub, *_ in k._kept_hoods[5]
                                   for name in ("sense", "hood-radius"))
    reads.clear()
    monkeypatch.setattr(K, "_static_reading", lambda *a: None)   # never kept: the general path
    assert _values(_kernel().run(6)) == got
    assert len(reads) >= 6 * 2 * blocks   # (every block, every round)


def test_kept_readings_are_forgotten_past_the_bound(many_blocks, monkeypatch):
    monkeypatch.setattr(K, "SENSED_KEPT", 3)
    k = _kernel()
    got = _values(k.run(5))
    assert len(k._sensed) <= 3
    monkeypatch.setattr(K, "_static_reading", lambda *a: None)
    assert _values(_kernel().run(5)) == got


def test_spans_are_remembered_by_array_and_forgotten_past_the_bound(monkeypatch):
    spans = S._Spans()
    arrays = [np.arange(i, i + 5) for i in range(300)] + [np.array([3, 1, 2]),
                                                        np.array([0, 2, 3]), np.arange(0)]
    for a in arrays + arrays:
        assert spans(a) == S.span_of(a)
    assert len(spans.memo) <= spans.KEPT
    monkeypatch.setattr(S._Spans, "HELD", 12)
    spans = S._Spans()
    for a in arrays:
        assert spans(a) == S.span_of(a)
        assert spans.held <= 12 + 5
    a = arrays[0]
    assert spans(a) is spans(a)


def _clock_arrays(c):
    return [a.tobytes() for a in (c.count, c.send_at, c.last_fire, c._fire_at, c._send_at,
                                  c._state, c._istate)]


@pytest.mark.parametrize("comp", [True, False], ids=["compiled", "numpy"])
@pytest.mark.parametrize("reads", [1, 3, 1000])
def test_the_cycles_owed_writes_are_its_passes(monkeypatch, reads, comp):
    """Synchronous clocks in their cycle owe a round's writes until an array
    is asked for (``Clocks._owed``): read every round, every third, or at the
    end, the arrays are the ones every round's pass (or numpy's writes)
    writes, and so is every answer the clocks give meanwhile."""
    from proto_ref.kernel import clocks as C, compiled
    from proto_ref.platforms import load_platform
    from tests.kernel.fakes import next_due

    if comp and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    spec = load_platform("ideal").clock

    def run(owe: bool):
        with monkeypatch.context() as m:
            m.setattr(C.Clocks, "OWE", owe)
            m.setattr(C.Clocks, "AGENDA_MIN_SYNC", 0)
            c = C.Clocks(30, spec, np.random.default_rng(1))
            c.compiled = comp
            c.start(np.arange(30), 0.0)
            c.set_limit(None, 40)
            seen, owed = [], 0
            for step in range(50):
                t, send, fire = next_due(c)
                # (the one time owed, or the times written)
                stamp = np.broadcast_to(c.last_fire_over(slice(0, 30)), (30,))
                got = [t, send.tobytes(), stamp.tobytes()]
                if len(fire):
                    got += [x.tobytes() for x in c.fire(fire, t)]
                owed += c._owed is not None
                if step % reads == 0:
                    got += _clock_arrays(c)
                seen.append(got)
            seen.append(_clock_arrays(c))
            return seen, owed

    kept, owed = run(True)
    plain, none = run(False)
    assert kept == plain
    assert none == 0 and owed > 20


@pytest.mark.parametrize("record", ["final", "all"])
@pytest.mark.parametrize("backend", ["numba", "fused"])
def test_a_run_on_owed_clocks_is_the_written_ones(monkeypatch, backend, record):
    """A whole run (nothing reads the clocks' arrays between rounds: every
    round's records take the cycle's one count, ``Clocks.count_owed``) and a
    second one after it give the same trace, stamps and clocks whether the
    cycle's writes are owed or made every round (by the compiled clocks'
    pass under numba, numpy's writes under fused)."""
    from proto_ref.kernel import compiled

    if backend == "numba" and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    owed = []

    def run(owe: bool):
        with monkeypatch.context() as m:
            C = __import__("proto_ref.kernel.clocks", fromlist=["x"])
            m.setattr(C.Clocks, "OWE", owe)
            pay = C.Clocks._pay
            m.setattr(C.Clocks, "_pay", lambda self: owed.append(self._compiled) or pay(self))
            k = _kernel("(distance-to (sense 1))", backend=backend)
            k.record_mode = record
            first = _values(k.run(8))
            stamps = k.outbox_stamp.tobytes()
            return first, stamps, _values(k.run(12)), _clock_arrays(k.clocks)

    assert run(True) == run(False)
    assert owed and set(owed) == {backend == "numba"}
    assert len(owed) < 6   # (paid where a run starts or ends, not every round)


def _faults(which: str):
    from proto_ref.kernel import faults as F

    if which == "none":
        return ()
    out = [F.Kill(6.0, devices=(3, 40, 41)),
           F.Displace(11.0, vector=(0.5, -0.2), region=lambda p: p[:, 0] > 3.0),
           F.Poke(12.0, sensor="sense", value=1.0, devices=(5, 6), index=1)]
    if which == "add":   # (slots for newcomers: every device is not every slot)
        out.append(F.Add(9.0, positions=[[1.0, 1.0], [2.5, 0.5]]))
    return out


@pytest.mark.parametrize("backend", ["numba", "fused"])
@pytest.mark.parametrize("faults", ["none", "kill", "add"])
def test_an_outbox_exchanged_is_the_copied_one(monkeypatch, backend, faults):
    """A broadcast of every device hands the pending exports over by exchanging
    the stores' blocks (``SlotStore.exchange_keys``, from any size here): the
    trace, the outbox (every bit, every validity) and the stamps are the
    copy's, before and after kills, a displacement and a poke (newcomers'
    slots: never exchanged), and over a second run."""
    from proto_ref.kernel import compiled

    if backend == "numba" and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    exchanged = []
    orig = S.SlotStore.exchange_keys

    def run(least: int):
        with monkeypatch.context() as m:
            m.setattr(S.SlotStore, "EXCHANGE_MIN", least)
            m.setattr(S.SlotStore, "exchange_keys",
                      lambda self, *a: exchanged.append(orig(self, *a)) or exchanged[-1])
            rng = np.random.default_rng(4)
            pos = rng.uniform(0, 4, (60, 2))
            env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
            k = build_kernel(parse("(tup (distance-to (sense 1)) (max-hood (nbr (mid))))"),
                             Medium.from_points(pos, 1.0, weights="mit"), environment=env,
                             rng=np.random.default_rng(4), platform="ideal", backend=backend,
                             faults=_faults(faults))
            got = [_values(k.run(8)), _values(k.run(14))]
            box = k.outbox
            got += [sorted(box.shapes.items(), key=str), k.outbox_stamp.tobytes()]
            got += [(key, box.blocks[key].tobytes(), box.valid[key].tobytes())
                    for key in sorted(box.blocks, key=str)]
            return got

    kept = run(0)
    assert any(exchanged) == (faults != "add")
    exchanged.clear()
    assert run(1 << 40) == kept
    assert not any(exchanged)


def _rounds(trace):
    return [(r.t, np.asarray(r.value).tobytes(), r.positions.tobytes(), r.fired.tobytes(),
             r.alive.tobytes()) for r in trace.rounds]


@pytest.mark.parametrize("faults", ["none", "kill", "add"])
def test_records_of_a_span_are_the_scattered_ones(many_blocks, monkeypatch, faults):
    """A block's records (every row at one round, the rows a span) written by
    slices give the records the scatter by rows gives: times, values,
    positions, who fired, who lived, through kills, moves and newcomers."""
    from proto_ref.kernel import records as R

    def run():
        rng = np.random.default_rng(6)
        pos = rng.uniform(0, 4, (70, 2))
        env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
        k = build_kernel(parse(PROGRAM), Medium.from_points(pos, 1.0, weights="mit"),
                         environment=env, rng=np.random.default_rng(6), platform="ideal",
                         faults=_faults(faults), record="all")
        return _rounds(k.run(14))

    sliced = run()
    monkeypatch.setattr(R, "spans", lambda rows: None)
    assert run() == sliced
