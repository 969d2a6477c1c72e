"""The store's steady paths (a recurring span: the same rows array, the same
blocks) store and read what its general paths do, and step aside whenever
anything differs: another shape, a mask not of every row, a new key, blocks
replaced or written from outside."""

import numpy as np

from proto_ref.kernel import store as store_mod
from proto_ref.kernel.store import SlotStore


N = 7


def _twins(order="C"):
    """A store written by ``write_all`` and one by its general path only."""
    return SlotStore(N, order=order), SlotStore(N, order=order)



def _warmed():
    """Twin stores with two steady rounds written over every row (the plan made)."""
    rows = np.arange(N)
    fast, walked = _twins()
    for r in range(2):
        _write(fast, walked, rows, _round(r))
    return rows, fast, walked

def _write(fast, walked, rows, items):
    fast.write_all(rows, items)
    walked._write_general(rows, list(items), store_mod.spans(rows) if len(rows) else None)


def _same(a: SlotStore, b: SlotStore):
    assert list(a.blocks) == list(b.blocks)
    for key in a.blocks:
        assert a.shapes[key] == b.shapes[key]
        np.testing.assert_array_equal(a.blocks[key], b.blocks[key])
        np.testing.assert_array_equal(a.valid[key], b.valid[key])


def _reads(store, rows):
    """``read`` of every key valid somewhere (what ``read_valid`` answers)."""
    out = {}
    for key in list(store.blocks):
        value, valid = store.read(key, rows)
        if valid.any():
            out[key] = (value, valid)
    return out


def _same_value(a, b):
    if isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b)
        for x, y in zip(a, b):
            _same_value(x, y)
    else:
        assert a.shape == b.shape and a.dtype == b.dtype
        assert a.tobytes() == b.tobytes()


def _same_reads(store, rows):
    got, want = store.read_valid(rows), _reads(store, rows)
    assert list(got) == list(want)
    for key in got:
        _same_value(got[key][0], want[key][0])
        np.testing.assert_array_equal(got[key][1], want[key][1])
    return got


def _round(r, every=None):
    """A round's exports as a distance-to round has them: a pair, a column
    twice, empty values, under one mask."""
    d = np.arange(N, dtype=float) + r
    v = d * 0.5
    mask = np.ones(N, dtype=bool) if every is None else every
    return [(0, ((d, v), mask)), (1, (d, mask)), (2, ((), mask)), (3, (d, mask))]


def test_recurring_rounds_store_what_the_general_path_stores():
    rows = np.arange(N)
    for order in ("C", "F"):
        fast, walked = _twins(order)
        general = fast._write_general
        walks = []
        fast._write_general = lambda rows, items, sl: (walks.append(1), general(rows, items, sl))
        for r in range(4):
            _write(fast, walked, rows, _round(r))
            _same(fast, walked)
            _same_reads(fast, rows)
        assert len(walks) == 1      # (the first round only: the keys were new)


def test_a_mask_not_of_every_row_takes_the_general_path():
    rows, fast, walked = _warmed()
    some = np.arange(N) % 2 == 0
    _write(fast, walked, rows, _round(5, every=some))
    _same(fast, walked)
    assert not fast.valid[1][1]
    _same_reads(fast, rows)
    _write(fast, walked, rows, _round(6))            # every row again: all valid
    _same(fast, walked)
    assert fast.valid[1].all()


def test_masks_not_arrays_of_bools_and_no_mask():
    rows, fast, walked = _warmed()
    d = np.full(N, 3.0)
    _write(fast, walked, rows, [(1, (d, None)), (3, (d, True))])
    _same(fast, walked)
    _write(fast, walked, rows, [(1, (d, [True] * N)), (3, (d + 1, np.ones(N)))])
    _same(fast, walked)


def test_a_new_key_or_shape_midway_writes_the_rest_by_the_general_path():
    rows, fast, walked = _warmed()
    d = np.arange(N, dtype=float) * 3
    # key 1 now a pair, key 4 new, key 3 (after them) still a column
    items = [(2, ((), None)), (1, ((d, d), None)), (4, (d, None)), (3, (d + 1, None))]
    _write(fast, walked, rows, items)
    _same(fast, walked)
    assert fast.shapes[1] == (None, None) and fast.shapes[4] is None
    for r in range(2):
        _write(fast, walked, rows, items)
        _same(fast, walked)
        _same_reads(fast, rows)
    # a pair of the wrong length, a pair with a column of ints, a nested value
    _write(fast, walked, rows, [(0, ((d, d, d), None))])
    _write(fast, walked, rows, [(1, ((d, np.arange(N)), None))])
    _write(fast, walked, rows, [(4, ((d, (d, d)), None))])
    _same(fast, walked)
    _same_reads(fast, rows)


def test_a_validity_written_from_outside_is_read_and_rewritten():
    rows, fast, walked = _warmed()
    for s in (fast, walked):   # (as ``DeviceBatch.drop_state`` and ``Kernel._apply`` do)
        s.valid[1][rows] = False
        s.valid[0][2] = False
    got = _same_reads(fast, rows)
    assert 1 not in got and not got[0][1][2]
    _write(fast, walked, rows, _round(3))
    _same(fast, walked)
    assert fast.valid[1].all() and fast.valid[0].all()


def test_reads_are_fresh_arrays():
    rows, fast, walked = _warmed()
    got = fast.read_valid(rows)
    before = fast.blocks[0].copy()
    for value, valid in got.values():
        for col in value if isinstance(value, tuple) else (value,):
            assert col.flags.c_contiguous and col.base is None
            col[...] = -1.0
        valid[...] = False
    np.testing.assert_array_equal(fast.blocks[0], before)
    assert fast.valid[0].all()


def test_other_rows_and_part_spans():
    rows = np.arange(N)
    fast, walked = _twins()
    _write(fast, walked, rows, _round(0))
    part = np.arange(2, 5)
    scattered = np.array([0, 3, 6])
    d = np.arange(3, dtype=float) + 10
    for sub in (part, scattered, part, rows[2:5], part):
        _write(fast, walked, sub, [(1, (d, None)), (0, ((d, d + 1), None)), (2, ((), None))])
        _same(fast, walked)
        _same_reads(fast, sub)
    _write(fast, walked, rows, _round(1))
    _same(fast, walked)
    _same_reads(fast, rows)


def test_exchanged_blocks_are_written_afresh():
    rows = np.arange(N)
    a, b = SlotStore(N), SlotStore(N)
    ref_a, ref_b = SlotStore(N), SlotStore(N)
    for s in (a, b, ref_a, ref_b):
        s.EXCHANGE_MIN = 1
    for r in range(2):
        for s, ref in ((a, ref_a), (b, ref_b)):
            _write(s, ref, rows, _round(r))
    assert a.exchange_keys(b, rows) and ref_a.exchange_keys(ref_b, rows)
    for r in range(2, 4):
        _write(b, ref_b, rows, _round(r))
        _same(b, ref_b)
        _same(a, ref_a)
        _same_reads(b, rows)


def test_copy_keys_of_recurring_rows_follow_replaced_blocks():
    rows = np.arange(N)
    src, out, ref = SlotStore(N), SlotStore(N), SlotStore(N)
    for r in range(2):
        src.write_all(rows, _round(r))
        out.copy_keys(src, rows)
        for key in list(src.blocks):
            ref.copy_rows(src, key, rows)
        _same(out, ref)
    d = np.arange(N, dtype=float) - 4
    src.write_all(rows, [(1, ((d, d), None)), (5, (d, None))])   # a reshaped key, a new one
    out.copy_keys(src, rows)
    for key in list(src.blocks):
        ref.copy_rows(src, key, rows)
    _same(out, ref)
    some = np.arange(N) % 3 == 0
    src.write_all(rows, [(3, (d * 2, some))])                    # not every row valid
    out.copy_keys(src, rows)
    for key in list(src.blocks):
        ref.copy_rows(src, key, rows)
    _same(out, ref)


def test_same_tells_bits_and_flags_apart_below_and_above_the_bytes_bound(monkeypatch):
    for bound in (store_mod.BYTES_COMPARED, 0):   # (bytes compared; numpy's comparison)
        monkeypatch.setattr(store_mod, "BYTES_COMPARED", bound)
        a = np.array([[0.0], [np.nan], [1.5]])
        assert store_mod.same_bits(a, a.copy())
        assert not store_mod.same_bits(a, np.array([[-0.0], [np.nan], [1.5]]))
        b = a.copy()
        b.view(np.int64)[1, 0] ^= 1                      # another NaN payload
        assert not store_mod.same_bits(a, b)
        wide = np.arange(12.0).reshape(4, 3)
        assert store_mod.same_bits(wide[:, 1:2], wide[:, 1:2].copy())   # strided
        assert not store_mod.same_bits(wide[:, 1:2], wide[:, 2:3])
        s = SlotStore(3)
        rows = np.arange(3)
        s.write_all(rows, [(0, (np.array([1.0, np.nan, 2.0]), None)),
                           (1, (np.array([1.0, np.nan, 2.0]), None))])
        assert s.same(0, 1)
        s.valid[1][2] = False
        assert not s.same(0, 1)
        s.valid[1].view(np.uint8)[2] = 2                 # a flag's byte other than 1
        assert s.same(0, 1)
        s.blocks[1][0, 0] = -1.0
        assert not s.same(0, 1)
