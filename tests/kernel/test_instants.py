"""The instant loop's shortcuts change no result (clocks.Agenda, the rounds
done kept between instants, records skipped when nothing is pending).

Each shortcut is switched off by a class attribute or a monkeypatch and
the run compared bit for bit: values, record times, who fired, positions
and the message counts — with faults (kill, add, displace, poke), on a
blackboard and on neighbour tables, with and without a scheduler tick.
"""

import numpy as np
import pytest

from proto_ref.kernel.clocks import Clocks
from proto_ref.kernel.engine import build_kernel
from proto_ref.kernel.faults import Add, Displace, Kill, Poke
from proto_ref.language.loader import parse
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment

FAULTS = (Kill(2.25, devices=(7, 3, 4)), Displace(3.45, vector=(0.3, 0.0), devices=(5, 6, 7)),
          Add(4.15, positions=np.array([[1.0, 1.0], [2.0, 0.5]])),
          Poke(2.65, sensor="sense", value=1.0, devices=(10, 11), index=1))


def _run(platform, program="(distance-to (sense 1))", faults=FAULTS, rounds=7, n=60,
         record="all", backend=None):
    rng = np.random.default_rng(5)
    pos = rng.uniform(0, 4, (n, 2))
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
    k = build_kernel(parse(program), Medium.from_points(pos, 1.0, weights="mit"),
                     environment=env, rng=np.random.default_rng(5), platform=platform,
                     faults=faults, record=record, backend=backend)
    tr = k.run(rounds)
    return ([np.asarray(r.value, dtype=float) for r in tr.rounds], [r.t for r in tr.rounds],
            [r.fired.copy() for r in tr.rounds], [r.positions for r in tr.rounds], dict(k.stats))


def _same(a, b):
    assert len(a[0]) == len(b[0])
    for x, y in zip(a[0], b[0]):
        np.testing.assert_array_equal(x, y)
    assert a[1] == b[1] and a[4] == b[4]
    for x, y in zip(a[2], b[2]):
        np.testing.assert_array_equal(x, y)
    for x, y in zip(a[3], b[3]):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("platform", ["sim", "swarmbot", "icreate", "mica2", "ideal"])
@pytest.mark.parametrize("program", ["(distance-to (sense 1))", "(mov (disperse))"])
def test_the_agenda_is_a_scan_of_every_device(monkeypatch, platform, program):
    monkeypatch.setattr(Clocks, "AGENDA_MIN", 0)
    monkeypatch.setattr(Clocks, "AGENDA_MIN_SYNC", 0)
    monkeypatch.setattr(Clocks, "AGENDA_MIN_VARIED", 0)   # (unequal periods: scanned at any size)
    kept = _run(platform, program)
    monkeypatch.setattr(Clocks, "AGENDA_MIN", 1 << 40)
    monkeypatch.setattr(Clocks, "AGENDA_MIN_SYNC", 1 << 40)
    monkeypatch.setattr(Clocks, "AGENDA_MIN_VARIED", 1 << 40)
    scanned = _run(platform, program)
    _same(kept, scanned)


@pytest.mark.parametrize("platform", ["sim", "ideal", "swarmbot"])
def test_rounds_done_kept_between_instants_is_the_count(monkeypatch, platform):
    """The slowest live device's round count, kept between instants, is the
    one counted afresh at every instant: the progress feed and the records
    (record = "final" and "all") are the same, across kills and additions."""
    from proto_ref.kernel.kernel import Kernel

    def run(record):
        seen = []
        rng = np.random.default_rng(2)
        k = build_kernel(parse("(distance-to (sense 1))"),
                         Medium.from_points(rng.uniform(0, 4, (50, 2)), 1.0, weights="mit"),
                         environment=Environment().set_region("sense", 1, lambda p: p[:, 0] < 1),
                         rng=np.random.default_rng(2), platform=platform, faults=FAULTS,
                         record=record)
        tr = k.run(6, progress=lambda d, r: seen.append((d, k.t)))
        return seen, [np.asarray(r.value, dtype=float) for r in tr.rounds], [r.t for r in tr.rounds]

    for record in ("all", "final"):
        kept = run(record)
        with monkeypatch.context() as m:
            m.setattr(Kernel, "_fired", lambda self, rows: setattr(self, "_done", None))
            counted = run(record)
        assert kept[0] == counted[0] and len(kept[0]) > 3
        assert kept[2] == counted[2]
        for a, b in zip(kept[1], counted[1]):
            np.testing.assert_array_equal(a, b)


def test_a_blocked_batch_compares_its_slots_once(monkeypatch):
    """``received.same`` (a comparison over every device) is asked once per
    batch, not once per block; the run is the one without the memo.

    On the fused backend: it is the one that asks (``rt.nbr_again``, the
    second ``nbr`` of ``x``). The numba backend asks nothing here: both nbrs
    are read only by kernels, which read the board's column itself
    (``jit.nbr_board``), so there is no second gather to spare."""
    from proto_ref.kernel import kernel as K
    from proto_ref.kernel import store, topology

    monkeypatch.setattr(topology.block_bounds, "__defaults__", (60,))   # many blocks
    calls = []
    inner = store.same_bits

    def counted(a, b):
        calls.append(1)
        return inner(a, b)
    monkeypatch.setattr(store, "same_bits", counted)
    program = "(let ((x (rep t 0 (+ t (1st (coord)))))) (tup (min-hood+ (nbr x)) (max-hood (nbr x))))"
    shared = _run("ideal", program, faults=(), rounds=4, backend="fused")
    per_batch = len(calls)
    calls.clear()
    monkeypatch.setattr(K, "_share_same", lambda parts: None)
    alone = _run("ideal", program, faults=(), rounds=4, backend="fused")
    _same(shared, alone)
    assert 0 < per_batch < len(calls)


def test_recurring_board_batches_are_found_by_identity(monkeypatch):
    """The agenda hands a recurring batch the same rows array every round, so
    its topology is found without hashing the rows (Kernel._board_topo)."""
    from proto_ref.kernel import topology

    monkeypatch.setattr(Clocks, "AGENDA_MIN", 0)
    calls = []
    inner = topology.TopologyCache.get

    def get(self, *a, **kw):
        calls.append(1)
        return inner(self, *a, **kw)
    monkeypatch.setattr(topology.TopologyCache, "get", get)
    kept = _run("sim", faults=(), rounds=8)
    instants = kept[4]["batches"]
    assert 0 < len(calls) < instants / 3
