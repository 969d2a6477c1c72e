"""The neighbour tables' compiled merge of new entries
(kernel/compiled_insert.py) against the numpy merge
(``NeighbourTable._insert``): the same tables bit for bit — records (NaN
payloads, -0.0), senders, each slot's link and the link cache, each row's
own place and count, the rows' change epochs, the width — over inserts at
a row's start, end and middle, into rows of only their own entry, filling
rows to the capacity, widening the rows, a receiver with more new entries
than the insertion sort takes, few entries (a sort of their keys) and
many (a count by receiver). The loop numba compiles runs here as Python
too, so the test needs no numba."""

import math

import numpy as np
import pytest

from proto_ref.kernel import compiled, compiled_insert
from proto_ref.kernel.neighbourhood import NeighbourTable


def _tables(n, capacity, width, links):
    plain = NeighbourTable(n, capacity, 2, width=width)
    merged = NeighbourTable(n, capacity, 2, width=width)
    merged.compiled = True
    if links:   # a link graph: link r * n + s from s to r
        token = object()
        for t in (plain, merged):
            t._links = (token, np.full(n * n, -1, dtype=np.int64))
    return plain, merged


def _records(rng, m, cols):
    """Records with NaNs of several payloads and -0.0 among the values."""
    rec = rng.normal(size=(m, cols))
    bits = rec.view(np.int64)
    nan = rng.random((m, cols)) < 0.1
    bits[nan] = np.int64(0x7FF0000000000000) | rng.integers(1, 1 << 51, int(nan.sum()))
    rec[rng.random((m, cols)) < 0.05] = -0.0
    return rec


def _new_pairs(table, rng, rows, per_row, where):
    """New (receiver, sender) pairs, in a shuffled arrival order: up to
    ``per_row`` each for ``rows``, senders not yet in the row, below
    (``start``), above (``end``) or among (``middle``) its senders."""
    W, n = table.width, table.n
    r_out, s_out = [], []
    for r in rows:
        have = set(table.sender[r * W:r * W + table.count[r] + 1].tolist())
        free = [s for s in range(n) if s not in have]
        if where == "start":
            free = [s for s in free if s < min(have)]
        elif where == "end":
            free = [s for s in free if s > max(have)]
        room = table.capacity - table.count[r]
        k = int(min(per_row, len(free), room if not math.isinf(room) else per_row))
        for s in rng.choice(free, size=k, replace=False) if k else []:
            r_out.append(r)
            s_out.append(int(s))
    p = rng.permutation(len(r_out))
    return np.array(r_out, dtype=np.int64)[p], np.array(s_out, dtype=np.int64)[p]


def _insert_both(plain, merged, rng, r, s, linked):
    rec = _records(rng, len(r), plain.record.shape[1])
    if linked:
        links = np.where(rng.random(len(r)) < 0.8, r * plain.n + s, -1)
    else:
        links = np.full(len(r), -1, dtype=np.int64)
    plain._insert(r, s, rec.copy(), links.copy())
    merged._insert(r, s, rec.copy(), links.copy())


def _same(plain, merged, sorted_rows=True):
    assert merged.width == plain.width and merged.epoch == plain.epoch
    for name in ("record", "sender", "slot_link", "self_pos", "count", "changed"):
        a, b = getattr(plain, name), getattr(merged, name)
        assert a.shape == b.shape, name
        assert np.array_equal(a.view(np.int64), b.view(np.int64)), name
    if plain._links is not None:
        assert np.array_equal(plain._links[1], merged._links[1]), "link cache"
    # (and the table is a table: each row sorted, its own entry in place)
    W = merged.width
    if not sorted_rows:
        return
    for r in range(merged.n):
        run = merged.sender[r * W:r * W + merged.count[r] + 1]
        assert (np.diff(run) > 0).all() and run[merged.self_pos[r]] == r


@pytest.fixture(params=["python", "numba"])
def loop(request, monkeypatch):
    """The merge as Python (always) or compiled (where numba is)."""
    if request.param == "numba" and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    calls = []
    inner = (compiled_insert.insert_rows_py if request.param == "python"
             else compiled_insert.insert_rows)

    def counted(*args):
        got = inner(*args)
        calls.append(got)
        return got

    monkeypatch.setattr(compiled_insert, "insert_rows", counted)
    return calls


@pytest.mark.parametrize("linked", [False, True])
def test_the_compiled_merge_is_the_numpy_merge(loop, linked):
    """Steps of inserts into a table that starts one slot wide: the rows
    widen (twice), fill to their capacity, and take entries at their
    start, end and middle; some rows are only their own entry throughout."""
    rng = np.random.default_rng(3)
    n = 40
    plain, merged = _tables(n, 12, 1, linked)
    plan = [("middle", range(0, 30, 3), 1), ("start", range(0, 30), 2), ("end", range(0, 30), 2),
            ("middle", range(0, 30), 3), ("middle", range(30), 12), ("end", [5], 4)]
    for where, rows, per_row in plan:
        r, s = _new_pairs(plain, rng, rows, per_row, where)
        if len(r):
            _insert_both(plain, merged, rng, r, s, linked)
        _same(plain, merged)
    assert plain.width > 3                                    # widened
    assert (plain.count[:30] == 12).sum() > 20                # full rows
    assert (plain.count[30:] == 0).all()                      # own entry only
    assert 0 in loop and max(loop) > 1                        # merged; a widening asked for


def test_few_entries_and_a_crowded_receiver(loop):
    """Few entries in a large table (their keys sorted) and one receiver
    with more new entries than the insertion sort takes (an unbounded
    table), among many."""
    rng = np.random.default_rng(5)
    n = 400
    plain, merged = _tables(n, math.inf, 4, True)
    r, s = _new_pairs(plain, rng, [7, 200, 399], 2, "middle")        # m * 8 <= n
    assert len(r) * 8 <= n
    _insert_both(plain, merged, rng, r, s, True)
    _same(plain, merged)
    r1, s1 = _new_pairs(plain, rng, [11], compiled_insert.SMALL_GROUP + 20, "middle")
    r2, s2 = _new_pairs(plain, rng, range(0, 400, 2), 3, "middle")   # m * 8 > n
    _insert_both(plain, merged, rng, np.concatenate([r2, r1]), np.concatenate([s2, s1]), True)
    _same(plain, merged)
    assert plain.count[11] > compiled_insert.SMALL_GROUP
    assert loop.count(0) == 2


def test_a_receiver_hearing_a_sender_twice_is_left_to_numpy(loop):
    """One receiver with one new sender twice: the loop writes nothing and
    numpy merges (the table as numpy leaves it)."""
    rng = np.random.default_rng(1)
    plain, merged = _tables(10, 6, 3, False)
    r = np.array([2, 4, 2, 7], dtype=np.int64)
    s = np.array([5, 1, 5, 0], dtype=np.int64)
    _insert_both(plain, merged, rng, r, s, False)
    _same(plain, merged, sorted_rows=False)   # (row 2 holds sender 5 twice)
    assert loop == [-1]


@pytest.mark.parametrize("loop_", ["python", "numba"])
@pytest.mark.parametrize("many", [False, True])
def test_the_compiled_search_is_the_numpy_search(monkeypatch, loop_, many):
    """Pairs looked up by the compiled binary search find numpy's slots
    (a few pairs: each against its whole row; many: numpy's binary
    search): present and absent senders, own entries, full rows and rows
    of only their own entry, senders below and above a row's."""
    if loop_ == "numba" and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    if loop_ == "python":
        monkeypatch.setattr(compiled_insert, "search_rows", compiled_insert.search_rows_py)
    rng = np.random.default_rng(11)
    n = 300
    table = NeighbourTable(n, 10, 2, width=4)
    r, s = _new_pairs(table, rng, range(0, 200), 10, "middle")   # full rows, 200 on own only
    table._insert(r, s, _records(rng, len(r), table.record.shape[1]), np.full(len(r), -1))
    m = 20000 if many else 40
    qr = rng.integers(0, n, m)
    pick = rng.integers(0, table.width, m)
    qs = np.where(rng.random(m) < 0.6, table.sender[qr * table.width + pick], rng.integers(0, n, m))
    qs[qs < 0] = n - 1
    plain = table._search(qr, qs)
    table.compiled = True
    got = table._search(qr, qs)
    assert np.array_equal(got, plain)
    assert (plain >= 0).sum() > m // 3 and (plain < 0).sum() > m // 10
    assert (many and m * table.width > 1 << 16) or (not many and m * table.width <= 1 << 16)


@pytest.mark.parametrize("loop_", ["python", "numba"])
@pytest.mark.parametrize("linked", [False, True])
def test_the_compiled_removal_is_the_numpy_removal(monkeypatch, loop_, linked):
    """Removals by the compiled loop leave the table as numpy's removal
    does: a row's first and last entries, every neighbour of a row (its
    own entry left alone), several entries of one row, slots given out of
    order and twice; then entries admitted again into the emptied slots."""
    if loop_ == "numba" and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    if loop_ == "python":
        monkeypatch.setattr(compiled_insert, "remove_rows", compiled_insert.remove_rows_py)
        monkeypatch.setattr(compiled_insert, "insert_rows", compiled_insert.insert_rows_py)
    rng = np.random.default_rng(2)
    n = 60
    plain, merged = _tables(n, 9, 4, linked)
    r, s = _new_pairs(plain, rng, range(50), 9, "middle")
    _insert_both(plain, merged, rng, r, s, linked)
    W = plain.width

    def neighbours(row):
        at = row * W + np.arange(plain.count[row] + 1)
        return at[plain.sender[at] != row]

    picks = [   # (each of the table as the removals before it left it)
        lambda: np.array([neighbours(0)[0], neighbours(1)[-1]]),            # a row's first, last
        lambda: neighbours(2),                                               # all but its own
        lambda: np.concatenate([neighbours(3)[1:4], neighbours(4)[::2]]),
        lambda: np.array([neighbours(5)[2], neighbours(6)[0], neighbours(5)[2]]),  # unsorted, twice
        lambda: plain.entries()[rng.random(plain.size) < 0.3],
    ]
    for pick in picks:
        slots = pick()
        plain.remove(slots)
        merged.remove(slots)
        _same(plain, merged)
    assert plain.count[2] == 0 and plain.self_pos[2] == 0
    r, s = _new_pairs(plain, rng, range(n), 3, "middle")
    _insert_both(plain, merged, rng, r, s, linked)
    _same(plain, merged)


def test_indices_the_loops_would_not_check_are_left_to_numpy(loop):
    """A receiver or slot beyond the table reaches numpy (which refuses
    it), never the loops, which check no index."""
    rng = np.random.default_rng(4)
    plain, merged = _tables(10, 6, 3, False)
    for table in (plain, merged):
        with pytest.raises(IndexError):
            table._insert(np.array([3, 10]), np.array([1, 2]), _records(rng, 2, 8),
                          np.full(2, -1))
        with pytest.raises(IndexError):
            table.remove(np.array([len(table.sender) + 5]))
    assert loop == []


def test_a_swarmbot_run_with_the_table_loops_is_the_numpy_run(monkeypatch):
    """The tables' loops as Python, forced on (as numba's backend uses
    them compiled) in a SwarmBot run with kills, a move and newcomers:
    every round's values, the counts and the final tables are the numpy
    tables' bit for bit, and every loop did some of the work."""
    from proto_ref.kernel import compiled_expiry as E

    from .media import faulted_swarm

    def run():
        kernel, trace = faulted_swarm("swarmbot", "fused", 10)
        return [np.asarray(r.value) for r in trace.rounds], dict(kernel.stats), kernel.table

    plain = run()
    calls = {}

    def counted(name, fn):
        def call(*args):
            got = fn(*args)
            calls.setdefault(name, []).append(got)
            return got
        return call

    for name in ("insert_rows", "search_rows", "remove_rows"):
        monkeypatch.setattr(compiled_insert, name,
                            counted(name, getattr(compiled_insert, name + "_py")))
    monkeypatch.setattr(E, "expiry_due", E.expiry_due_py)
    monkeypatch.setattr(E, "expiry_read", E.expiry_read_py)
    monkeypatch.setattr(NeighbourTable, "compiled",
                        property(lambda self: True, lambda self, v: None))
    looped = run()
    assert looped[1] == plain[1]
    for a, b in zip(looped[0], plain[0]):
        assert np.array_equal(a, b, equal_nan=True)
    _same(plain[2], looped[2])
    assert 0 in calls["insert_rows"] and 0 in calls["remove_rows"] and calls["search_rows"]
