"""The numpy delivery's shortcuts give what the plain rules give, bit for bit:
skipped draws leave the random stream where the draws would, the expiry
bounds follow every message, kept work arrays hold what fresh takes do."""

import numpy as np
import pytest

from proto_ref.kernel import neighbourhood as nb
from proto_ref.kernel.neighbourhood import NeighbourTable, _full_ids, _take_rows, work
from proto_ref.kernel.radio import deliver, skip


@pytest.mark.parametrize("bits", [np.random.PCG64, np.random.PCG64DXSM, np.random.MT19937,
                                  np.random.Philox])
@pytest.mark.parametrize("half", [False, True])
def test_a_skip_leaves_the_stream_where_the_draws_would(bits, half):
    a, b = np.random.Generator(bits(7)), np.random.Generator(bits(7))
    if half:   # a buffered 32-bit half (PCG64's advance would drop it)
        a.integers(0, 10, dtype=np.int32)
        b.integers(0, 10, dtype=np.int32)
    a.random(1234)
    skip(b, 1234)
    skip(b, 0)
    assert np.array_equal(a.random(50), b.random(50))
    assert np.array_equal(a.integers(0, 1 << 30, 20, dtype=np.int32),
                          b.integers(0, 1 << 30, 20, dtype=np.int32))


class _Comm:
    def __init__(self, tx_loss, rx_loss):
        self.tx_loss, self.rx_loss, self.model = tx_loss, rx_loss, "unit-disk"


class _Graph:
    def reach_probability(self, d):
        return 1.0


def _deliver_drawing_all(comm, senders, q, packets, rng):
    """``deliver`` as it was: every draw made and kept."""
    ok = None
    single = int(packets.min(initial=1)) >= int(packets.max(initial=1))
    for k in range(int(packets.max(initial=1))):
        tx_draw = rng.random(len(senders))
        rx_ok = rng.random(len(q)) >= comm.rx_loss
        rng.random(len(q))
        if comm.tx_loss > 0:
            rx_ok &= (tx_draw >= comm.tx_loss)[q]
        got = rx_ok if single else (packets[q] <= k) | rx_ok
        ok = got if ok is None else ok & got
    return ok


@pytest.mark.parametrize("tx_loss", [0.0, 0.3])
@pytest.mark.parametrize("packets", [1, 3])
def test_deliver_draws_as_it_did(tx_loss, packets):
    senders = np.arange(40)
    q = np.repeat(senders, 7)
    pk = np.full(40, packets)
    pk[::5] = 1
    comm = _Comm(tx_loss, 0.2)
    a, b = np.random.default_rng(3), np.random.default_rng(3)
    got = deliver(_Graph(), comm, senders, q, None, pk, a)
    want = _deliver_drawing_all(comm, senders, q, pk, b)
    assert np.array_equal(got, want)
    assert np.array_equal(a.random(10), b.random(10))


@pytest.mark.parametrize("seed", range(4))
def test_the_bounds_follow_every_message(seed):
    rng = np.random.default_rng(seed)
    n = 50
    table = NeighbourTable(n, 8, 2)
    # (seed 0: every bound below every timeout sent, the shortcut's case)
    table.soonest[:] = rng.uniform(0.0, 3.9 if seed == 0 else 5.0, n)
    if seed % 2:
        table.soonest[rng.integers(0, n, 5)] = np.inf   # rows with no neighbour
    senders = 30
    expires = rng.uniform(4.0 if seed < 2 else 0.0, 9.0, senders)
    m = 200
    via = np.sort(rng.integers(0, senders, m))
    receiver = rng.integers(0, n, m)
    slot = receiver * table.width + 1
    want = table.soonest.copy()
    np.minimum.at(want, receiver, expires[via])
    for given in (receiver, None):
        t = NeighbourTable(n, 8, 2)
        t.soonest[:] = table.soonest
        t._follow_bounds(slot, via, expires, given)
        assert np.array_equal(t.soonest, want)


def test_kept_work_arrays_take_what_fresh_ones_do():
    rng = np.random.default_rng(1)
    a = rng.standard_normal((300, 8))
    for m in (10, 250, 40, 600):
        at = rng.integers(0, 300, m)
        out = _take_rows(a, at, work("test", m, 8))
        assert np.array_equal(out, a[at])
        assert out.flags.c_contiguous and out.ctypes.data % 64 == 0
    assert np.array_equal(_full_ids(5), np.full(5, -1))
    big = _full_ids(nb.HUGE_IDS // 8 + 3)
    assert big.dtype == np.int64 and (big == -1).all() and big.flags.writeable


def test_a_board_of_two_columns_reads_what_a_gather_does():
    from proto_ref.kernel.topology import Topology

    rng = np.random.default_rng(2)
    n = 30
    rows = np.arange(0, n, 3)
    indptr = np.arange(0, 3 * len(rows) + 1, 3)
    nbr = np.sort(rng.choice(n, (len(rows), 3)), axis=1).reshape(-1)
    topo = Topology.build(rows, indptr, nbr)
    block = rng.standard_normal((n, 2))          # columns strided: a fancy read
    valid = rng.random(n) < 0.7
    (x, y), ok = topo.values(block, valid, (None, None), topo.dst)
    for got, c in ((x, 0), (y, 1)):
        want = block[topo.dst, c]
        want[topo.self_idx] = 0.0
        assert np.array_equal(got, want)
    want_ok = valid[topo.dst]
    want_ok[topo.self_idx] = False
    assert np.array_equal(ok, want_ok)
