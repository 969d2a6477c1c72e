"""What a synchronous round keeps from the last one (kernel._hood's hoods,
the store's fast paths) is what a fresh build gives, and is dropped when
what it came from changes."""

import numpy as np

from proto_ref.kernel import store as store_mod
from proto_ref.kernel.engine import build_kernel
from proto_ref.kernel.store import SlotStore, _gather_value, same_bits
from proto_ref.language.loader import parse
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment


def _kernel(n=60, seed=3):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 4, (n, 2))
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
    return build_kernel(parse("(distance-to (sense 1))"), Medium.from_points(pos, 1.0),
                        environment=env, rng=np.random.default_rng(seed), platform="ideal")


def _settled():
    """(kernel, every row, its time, its hoods) after three rounds."""
    k = _kernel()
    k.run(3)
    rows = np.arange(k.n)
    t = float(k.t)
    return k, rows, t, k._hood(rows, t, blocked=True)


def test_a_recurring_batch_keeps_its_hoods_and_reads_its_board_afresh():
    k, rows, t, first = _settled()
    again = k._hood(rows, t, blocked=True)
    assert [p[2] for p in again] == [p[2] for p in first]
    assert all(a[2] is b[2] for a, b in zip(first, again))          # the hoods kept
    assert all(a[3] is not b[3] for a, b in zip(first, again))      # new readers
    key = next(iter(k.outbox.blocks))
    assert again[0][3].every(key)
    k.outbox.valid[key][0] = False       # a sender's value lost since: asked again
    third = k._hood(rows, t, blocked=True)
    assert third[0][2] is first[0][2] and not third[0][3].every(key)
    assert again[0][3].every(key)        # (the older reader's answer was its batch's)


def test_moved_positions_make_the_hoods_again():
    k, rows, t, first = _settled()
    k.positions = k.positions + 0.0      # the same places, another array: a new version
    k.pos_version += 1
    moved = k._hood(rows, t, blocked=True)
    assert moved[0][2] is not first[0][2]
    np.testing.assert_array_equal(moved[0][2].range, first[0][2].range)


def test_a_kept_hood_gives_the_run_a_fresh_kernel_gives():
    a, b = _kernel(), _kernel()
    a.run(6)
    b.run(3)
    b._kept_hoods = None                 # every later batch as if first seen
    real = b._hood
    b._hood = lambda rows, t, blocked=False: (setattr(b, "_kept_hoods", None),
                                              real(rows, t, blocked))[1]
    b.run(6)
    np.testing.assert_array_equal(a.trace.rounds[-1].value, b.trace.rounds[-1].value)


def test_the_stores_fast_paths_store_what_the_walk_stores():
    n = 5
    rows = np.arange(n)
    d, v = np.linspace(0, 1, n), np.linspace(2, 3, n)
    fast = SlotStore(n)
    fast.write_all(rows, [(0, ((), np.ones(n, dtype=bool))),
                          (1, ((d, v), np.ones(n, dtype=bool)))])
    walked = SlotStore(n)
    for key, value in ((0, ()), (1, (d, v))):
        walked._fresh(key, store_mod.shape_of(value))
        walked._store(key, rows, slice(0, n), store_mod.shape_of(value), value,
                      np.ones(n, dtype=bool), True)
    for key in (0, 1):
        assert fast.shapes[key] == walked.shapes[key]
        np.testing.assert_array_equal(fast.blocks[key], walked.blocks[key])
        np.testing.assert_array_equal(fast.valid[key], walked.valid[key])
    got, ok = fast.read(1, rows)
    want = _gather_value(fast.blocks[1], slice(0, n), fast.shapes[1])
    assert isinstance(got, tuple) and len(got) == 2 and ok.all()
    for g, w in zip(got, want):
        np.testing.assert_array_equal(g, w)
        assert g.flags.c_contiguous and g.base is None     # fresh: the reader may keep it
    part = np.array([1, 3])
    mask = np.array([True, False])
    fast.write_all(part, [(1, ((d[:2] + 9, v[:2] + 9), mask))])   # (not every row: the walk)
    assert fast.blocks[1][1, 0] == d[0] + 9 and not fast.valid[1][3]


def test_same_bits_tells_zeros_and_nan_payloads_apart():
    a = np.array([[0.0], [np.nan]])
    assert same_bits(a, a.copy())                          # a NaN equals itself
    assert not same_bits(a, np.array([[-0.0], [np.nan]]))
    b = a.copy()
    b.view(np.int64)[1, 0] ^= 1                            # another NaN payload
    assert np.isnan(b[1, 0]) and not same_bits(a, b)
    s = SlotStore(2)
    s.write_all(np.arange(2), [(0, (np.array([1.0, 2.0]), None)),
                               (1, (np.array([1.0, 2.0]), None))])
    assert s.same(0, 1)
    s.valid[1][0] = False
    assert not s.same(0, 1)
