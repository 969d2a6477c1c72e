"""The neighbour table against a brute-force model (stateful), capacity, measurements."""

import math

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule

from proto_ref.kernel.neighbourhood import Localiser, NeighbourTable, hood_from_edges
from proto_ref.platforms import load_platform
from proto_ref.space.physics import prune_out_of_range

N = 8
RADIUS = 1.0


class TableMachine(RuleBasedStateMachine):
    """Adds (messages), removals (kills), moves (pruning), losses and timeouts."""

    @initialize(capacity=st.sampled_from([1, 2, 3, math.inf]), timeout=st.sampled_from([0.5, 1.0, 2.0]),
                width=st.sampled_from([None, 1, 2]))
    def setup(self, capacity, timeout, width):
        self.table = NeighbourTable(N, capacity, 2, width=width)   # any width to start
        self.capacity, self.timeout = capacity, timeout
        self.model = {r: {} for r in range(N)}   # receiver -> sender -> (expires, stamp, value)
        self.t = 0.0
        self.pos = np.zeros((N, 2))
        self.graph = object()   # a link graph: link r * N + s from s to r

    @rule(msgs=st.lists(st.tuples(st.integers(0, N - 1), st.integers(0, N - 1)), max_size=12, unique=True),
          lost=st.lists(st.booleans(), min_size=12, max_size=12), value=st.floats(-5, 5),
          by_link=st.booleans())
    def hear(self, msgs, lost, value, by_link):
        msgs = [(r, s) for (r, s), drop in zip(msgs, lost) if r != s and not drop]  # losses never arrive
        if not msgs:
            return
        r = np.array([m[0] for m in msgs])
        s = np.array([m[1] for m in msgs])
        vals = value + s.astype(float)
        expires = np.full(len(r), self.t + self.timeout)
        self.table.receive(r, s, self.t, np.full(len(r), self.t - 0.5), expires,
                           np.zeros((len(r), 2)), np.ones(len(r)),
                           {"x": (vals[:, None], np.ones(len(r), bool))},
                           links=(self.graph, r * N + s, N * N) if by_link else None)
        for (ri, si), v in zip(msgs, vals):
            row = self.model[ri]
            if si in row or len(row) < self.capacity:
                row[si] = (self.t + self.timeout, self.t - 0.5, v)

    @rule(dt=st.floats(0.0, 1.5))
    def wait(self, dt):
        self.t += dt
        self.table.expire(self.t)
        for row in self.model.values():
            for s in [s for s, (e, _, _) in row.items() if e < self.t]:
                del row[s]

    @rule(pick=st.lists(st.booleans(), min_size=N, max_size=N))
    def read_batch(self, pick):
        # a batch's records read (as grouping.TableJoin reads them): its rows'
        # bounds made exact from them (the invariant checks they still bound)
        rows = np.flatnonzero(pick)
        if not len(rows):
            return   # (no batch is empty)
        t = self.table
        indptr, slots, _dst, _self = t.hood_of(rows)
        t.bound(rows, indptr, t.records_of(slots).view(np.int64)[:, 0].copy())
        for r in rows:
            row = self.model[int(r)]
            assert t.soonest[r] == min([e for e, _, _ in row.values()], default=math.inf)

    @rule(dev=st.integers(0, N - 1))
    def kill(self, dev):
        self.table.forget_device(np.array([dev]))
        self.model[dev] = {}
        for row in self.model.values():
            row.pop(dev, None)

    @rule(dev=st.integers(0, N - 1), x=st.floats(-2, 2), y=st.floats(-2, 2))
    def move(self, dev, x, y):
        self.pos[dev] = (x, y)
        t = self.table
        e = t.entries()
        far = prune_out_of_range(self.pos[t.receiver], self.pos[t.senders], RADIUS)
        t.remove(e[far])
        for r, row in self.model.items():
            for s in [s for s in row if np.sum((self.pos[r] - self.pos[s]) ** 2) > RADIUS ** 2]:
                del row[s]

    @invariant()
    def agrees_with_model(self):
        t = self.table
        e = t.entries()
        got = {r: {} for r in range(N)}
        x = t.export("x")
        vals = x[0][0] if x is not None else np.zeros(t.sender.shape[0])
        for slot in e:
            r, s = int(slot // t.width), int(t.sender[slot])
            got[r][s] = (t.record[slot, 0], t.record[slot, 1], vals[slot])
        assert got == self.model
        assert np.array_equal(t.count, [len(self.model[r]) for r in range(N)])
        # each row: its own entry and its neighbours in id order, then free slots
        indptr, slots, dst, self_idx = t.hood_of(np.arange(N))
        for r in range(N):
            run = list(dst[indptr[r]:indptr[r + 1]])
            assert run == sorted(set(self.model[r]) | {r})
            assert dst[self_idx[r]] == r
        free = np.ones(len(t.sender), bool)
        free[slots] = False
        assert (t.sender[free] == -1).all() and (t.record[free, 0] == np.inf).all()
        assert (t.soonest <= t.record[:, 0].reshape(N, -1).min(axis=1)).all()
        if t._links is not None:   # the kept slots of links are exact
            cache = t._links[1]
            for link in np.flatnonzero(cache >= 0):
                slot = cache[link]
                assert t.slot_link[slot] == link
                assert (slot // t.width, t.sender[slot]) == (link // N, link % N)
            assert set(np.flatnonzero(cache >= 0)) == set(t.slot_link[t.slot_link >= 0])


TestTable = TableMachine.TestCase
TestTable.settings = settings(max_examples=60, stateful_step_count=25, deadline=None)


def test_capacity_keeps_the_first_heard_until_they_time_out():
    table = NeighbourTable(20, 3, 2)
    z = np.zeros((1, 2))

    def hear(senders, t):
        s = np.asarray(senders)
        table.receive(np.zeros(len(s), int), s, t, np.full(len(s), t), np.full(len(s), t + 1.0),
                      np.zeros((len(s), 2)), np.ones(len(s)), {})
    hear([5, 7, 9, 11, 13], 0.0)          # in arrival order: 5, 7, 9 win
    assert list(table.senders) == [5, 7, 9]
    hear([2, 3, 5], 0.5)                  # 5 refreshes; 2, 3 find no slot
    assert list(table.senders) == [5, 7, 9]
    table.expire(1.2)                     # 7 and 9 (heard at 0) time out; 5 stays
    assert list(table.senders) == [5]
    hear([3, 2, 4], 1.3)                  # two slots free: 3 then 2
    assert list(table.senders) == [2, 3, 5]


def test_hood_has_exact_self_edge_in_id_order():
    rows = np.array([4, 1])
    indptr = np.array([0, 2, 3])
    nbr = np.array([2, 7, 0])
    vec = np.array([[1.0, 0], [0, 2.0], [3.0, 4.0]])
    hood, where = hood_from_edges(rows, indptr, nbr, vec, np.array([1.0, 1, 1]), np.ones(3), np.array([9.0, 8.0]), 2)
    assert list(hood.dst) == [2, 4, 7, 0, 1]
    assert list(hood.is_self) == [False, True, False, False, True]
    assert list(hood.indptr) == [0, 3, 5]
    assert np.allclose(hood.range, [1, 0, 2, 5, 0])
    assert list(hood.lag[hood.is_self]) == [0, 0] and list(hood.weight[hood.is_self]) == [9, 8]


def test_swarmbot_ranging_error_matches_the_paper():
    loc = Localiser(load_platform("swarmbot").localisation, 1.0, np.random.default_rng(3))
    true = np.tile([[0.5, 0.0]], (20000, 1))
    m = loc.measure(true)
    r = np.linalg.norm(m, axis=1)
    ang = np.degrees(np.arctan2(m[:, 1], m[:, 0]))
    assert abs(r.std() - 0.020) < 0.002 and abs(r.mean() - 0.5) < 0.002
    assert abs(ang.std() - 2.0) < 0.1


def test_connectivity_only_reports_the_comm_range():
    loc = Localiser(load_platform("topobo").localisation, 0.8, np.random.default_rng(0))
    m = loc.measure(np.array([[0.1, 0.0], [0.0, 0.3]]))
    assert np.allclose(np.linalg.norm(m, axis=1), 0.8)


def test_ideal_measures_exactly():
    loc = Localiser(load_platform("ideal").localisation, 1.0, np.random.default_rng(0))
    v = np.random.default_rng(1).normal(size=(50, 3))
    assert np.array_equal(loc.measure(v), v)


def test_rows_widen_when_a_table_outgrows_them():
    """An unbounded table starts narrow and widens; entries, order and the
    kept link slots survive the move."""
    n, graph = 60, object()
    table = NeighbourTable(n, math.inf, 2)
    w0 = table.width

    def hear(r, senders, t):
        s = np.asarray(senders)
        r = np.full(len(s), r)
        table.receive(r, s, t, np.full(len(s), t), np.full(len(s), t + 5.0), np.zeros((len(s), 2)),
                      s.astype(float), {"x": (s[:, None] * 1.0, np.ones(len(s), bool))},
                      links=(graph, r * n + s, n * n))
    hear(3, [9, 1, 7, 4], 0.0)
    hear(3, list(range(10, 50)) + [2], 1.0)
    assert table.width > w0
    assert list(table.senders) == sorted([9, 1, 7, 4] + list(range(10, 50)) + [2])
    indptr, slots, dst, self_idx = table.hood_of(np.array([3, 0]))
    assert list(dst[indptr[0]:indptr[1]]) == sorted([1, 2, 3, 4, 7, 9] + list(range(10, 50)))
    assert list(dst[indptr[1]:]) == [0] and dst[self_idx[0]] == 3
    cols, ok = table.export("x", table.record[slots])
    assert np.array_equal(cols[0][dst != 3][:46], dst[dst != 3][:46].astype(float))
    assert np.array_equal(table.lookup(np.array([3, 3]), np.array([49, 5]),
                                       (graph, np.array([3 * n + 49, 3 * n + 5]), n * n)) // table.width,
                          [3, -1])


def test_both_searches_find_the_same_slots(monkeypatch):
    """A table's pairs are found by a row scan (a few) or a binary search of
    each row (many): the same slots, -1 for absent pairs."""
    from proto_ref.kernel import neighbourhood

    rng = np.random.default_rng(5)
    n = 40
    table = NeighbourTable(n, 6, 2)
    r = rng.integers(0, n, 400)
    s = rng.integers(0, n, 400)
    keep = r != s
    r, s = r[keep], s[keep]
    table.receive(r, s, 0.0, np.zeros(len(r)), np.full(len(r), 9.0), np.zeros((len(r), 2)),
                  np.ones(len(r)), {})
    qr, qs = rng.integers(0, n, 300), rng.integers(0, n, 300)
    scanned = table._search(qr, qs)
    monkeypatch.setattr(neighbourhood, "ROW_SCAN", 0)
    searched = table._search(qr, qs)
    assert np.array_equal(scanned, searched)
    assert (scanned >= 0).any() and (scanned < 0).any()
    hit = scanned >= 0
    assert np.array_equal(table.sender[scanned[hit]], qs[hit])
    assert np.array_equal(scanned[hit] // table.width, qr[hit])


def test_a_field_of_records_is_their_columns_bit_for_bit():
    # (the vector's two columns are copied as one item per row)
    table = NeighbourTable(10, 4, 2)
    rec = np.random.default_rng(0).normal(size=(50, 8))
    rec[3, 3], rec[4, 4], rec[5, 3] = -0.0, np.nan, np.inf
    for records in (rec, rec[::2], rec[:0], None):
        base = table.record if records is None else records
        for name in ("vec", "stamp", "weight"):
            got = table.field(name, records)
            want = np.ascontiguousarray(base[:, table.fields[name]])
            assert got.shape == want.shape and got.flags.c_contiguous
            assert np.array_equal(got.view(np.int64), want.view(np.int64))


def test_a_bound_from_records_is_their_exact_minimum():
    """``bound`` takes the timeouts' bits: their integer minimum is the float
    one (+inf rows included), and a negative (or -0) timeout, whose bits do
    not order so, still gives the float minimum."""
    table = NeighbourTable(4, 8, 2)
    for exp in ([[3.5, np.inf, 2.25], [np.inf], [7.0, 1e-300, 5.0], [np.inf, 0.5]],
                [[3.5, -1.0, -2.0], [np.inf], [-0.0, -4.0], [0.0, 1.0]]):
        lens = [len(e) for e in exp]
        indptr = np.concatenate([[0], np.cumsum(lens)])
        flat = np.array([x for e in exp for x in e])
        table.bound(np.arange(4), indptr, flat.view(np.int64))
        want = [min(e) for e in exp]
        assert np.array_equal(table.soonest.view(np.int64), np.array(want).view(np.int64))


def _random_table(seed, n=30, capacity=6):
    """A table after a seeded run of receives at increasing times (known
    neighbours refreshed, new ones admitted up to the capacity)."""
    rng = np.random.default_rng(seed)
    table = NeighbourTable(n, capacity, 2, width=1)
    for step in range(12):
        t = 0.5 * step
        m = int(rng.integers(5, 60))
        r, s = rng.integers(0, n, m), rng.integers(0, n, m)
        keep = r != s
        pairs = np.unique(np.stack([r[keep], s[keep]], 1), axis=0)
        r, s = pairs[:, 0], pairs[:, 1]
        k = len(r)
        table.receive(r, s, t, np.full(k, t), t + rng.uniform(0.5, 3.0, k), np.zeros((k, 2)),
                      np.ones(k), {"x": (rng.normal(size=(k, 1)), np.ones(k, bool))})
    return table


def _state(table):
    return (table.record.copy(), table.sender.copy(), table.count.copy(), table.soonest.copy(),
            table.self_pos.copy())


@pytest.mark.parametrize("loop", ["python", "numba"])
@pytest.mark.parametrize("seed", range(3))
def test_the_compiled_expiry_is_the_numpy_expiry(monkeypatch, loop, seed):
    """Expiries at rising times by the compiled loops (as Python, and
    compiled where numba is installed) leave the tables bit for bit as
    numpy's expiry does: the same entries dropped, the same bounds."""
    from proto_ref.kernel import compiled, compiled_expiry as E

    if loop == "numba" and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    if loop == "python":
        from proto_ref.kernel import compiled_insert as I   # (the removal's loop too)

        monkeypatch.setattr(E, "expiry_due", E.expiry_due_py)
        monkeypatch.setattr(E, "expiry_read", E.expiry_read_py)
        monkeypatch.setattr(I, "remove_rows", I.remove_rows_py)
    plain, looped = _random_table(seed), _random_table(seed)
    looped.compiled = True
    dropped = 0
    for t in (4.0, 5.2, 5.9, 6.6, 7.5, 9.0):
        got, want = looped.expire(t), plain.expire(t)
        assert got == want
        dropped += got
        for a, b in zip(_state(looped), _state(plain)):
            assert np.array_equal(a.view(np.int64) if a.dtype == float else a,
                                  b.view(np.int64) if b.dtype == float else b)
    assert dropped > 0


@pytest.mark.parametrize("loop", ["numpy", "python"])
def test_expiry_in_a_run_drops_what_a_full_scan_drops(monkeypatch, loop):
    """A SwarmBot run (loss, so entries time out; faults, so rows change):
    before every expiry each row's bound is at most its soonest timeout,
    and the expiry removes exactly the entries a scan of every slot finds
    late — no more rows are read than the bounds allow, none is missed."""
    from proto_ref.kernel import faults as F
    from proto_ref.kernel.engine import build_kernel
    from proto_ref.language.loader import parse
    from proto_ref.semantics.medium import Medium
    from proto_ref.space.sensors import Environment

    real = NeighbourTable.expire
    seen = {"calls": 0, "late": 0, "read": 0}

    def checked(table, t, rows=None):
        W = table.width
        exp = table.record[:, 0].reshape(table.n, W)
        assert (table.soonest <= exp.min(axis=1)).all()
        e = table.entries()
        late = e[table.record[e, 0] < t]
        want = set(zip((e // W).tolist(), table.sender[e].tolist())) - \
            set(zip((late // W).tolist(), table.sender[late].tolist()))
        seen["read"] += int(np.count_nonzero(table.soonest < t))
        got = real(table, t, rows)
        e = table.entries()
        assert got == len(late)
        assert set(zip((e // table.width).tolist(), table.sender[e].tolist())) == want
        assert not (table.record[e, 0] < t).any()
        seen["calls"] += 1
        seen["late"] += got
        return got

    monkeypatch.setattr(NeighbourTable, "expire", checked)
    if loop == "python":   # the compiled expiry's loops, as Python, on every table
        from proto_ref.kernel import compiled_expiry as E

        monkeypatch.setattr(E, "expiry_due", E.expiry_due_py)
        monkeypatch.setattr(E, "expiry_read", E.expiry_read_py)
        from proto_ref.kernel import compiled_insert as I   # (the merge's too)

        monkeypatch.setattr(I, "insert_rows", I.insert_rows_py)
        monkeypatch.setattr(I, "search_rows", I.search_rows_py)
        monkeypatch.setattr(I, "remove_rows", I.remove_rows_py)
        monkeypatch.setattr(NeighbourTable, "compiled",
                            property(lambda self: True, lambda self, v: None))
    pos = np.random.default_rng(0).uniform(0.0, 4.0, (80, 2))
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
    events = [F.Kill(2.5, devices=tuple(range(0, 80, 9))),
              F.Displace(4.5, vector=(0.5, -0.3), region=lambda p: p[:, 0] > 3.0)]
    kernel = build_kernel(parse("(distance-to (sense 1))"), Medium.from_points(pos, 1.0),
                          environment=env, rng=np.random.default_rng(0), platform="swarmbot",
                          faults=events)
    kernel.run(12)
    assert seen["calls"] > 50 and seen["late"] > 0
    # the batches' reads keep the bounds tight: a row is looked at about
    # once in 100 expiries (3 in 100 with bounds only lowered by messages,
    # about a third of the rows a round at ten fire instants a round)
    assert seen["read"] < 0.02 * 80 * seen["calls"]
