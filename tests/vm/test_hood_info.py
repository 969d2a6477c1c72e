"""What the fused backends read of a kernel's neighbourhood (fused_rt.HoodInfo)
and what a table group's hood derives only when asked (topology.KernelHood)."""

from __future__ import annotations

import numpy as np
import pytest

from proto_ref.kernel.topology import KernelHood
from proto_ref.runtime import Neighbourhood
from proto_ref.vm.backends import available
from proto_ref.vm.backends import fused_rt as rt


def _hood(deg, self_at, src=None, cls=KernelHood):
    """A hood of rows with ``deg`` edges, row i's self edge at offset self_at[i]
    (None: none), ``src`` given or left to derive."""
    indptr = np.zeros(len(deg) + 1, dtype=np.int64)
    np.cumsum(deg, out=indptr[1:])
    e = int(indptr[-1])
    rows = np.repeat(np.arange(len(deg)), deg)
    is_self = np.zeros(e, dtype=bool)
    idx = np.array([indptr[i] + k for i, k in enumerate(self_at) if k is not None],
                   dtype=np.int64)
    is_self[idx] = True
    h = cls(n=len(deg), indptr=indptr, src=rows if src is None else src, dst=rows,
            vec=np.zeros((e, 2)), lag=np.zeros(e), weight=np.ones(e), is_self=is_self)
    if cls is KernelHood:
        h.self_idx = idx
    return h, rows


def test_a_kernel_hood_derives_its_observers_when_first_asked():
    deg = [3, 1, 4, 2]
    h, rows = _hood(deg, [0, 0, 2, 1])
    lazy = KernelHood(n=h.n, indptr=h.indptr, src=None, dst=h.dst, vec=h.vec, lag=h.lag,
                      weight=h.weight, is_self=h.is_self)
    assert lazy._src is None and lazy.n_edges == 10
    np.testing.assert_array_equal(lazy.src, rows)
    assert lazy.src is lazy.src


def test_one_self_edge_a_row_is_read_off_the_rows_without_the_observers():
    h, rows = _hood([3, 1, 4, 2], [2, 0, 1, 0])
    h.src = None                          # (would be derived if read)
    info = rt.HoodInfo(h)
    assert h._src is None                 # the observers were never read
    np.testing.assert_array_equal(info.self_src, np.arange(4))
    assert info.self_in_order
    np.testing.assert_array_equal(info.has_other, [True, False, True, True])


def test_other_hoods_read_their_self_edges_observers():
    # a row without a self edge, another with two: not one a row
    for self_at, two in (([0, None, 1, 0], False), ([0, 0, 1, 0], True)):
        h, rows = _hood([3, 1, 4, 2], self_at)
        if two:
            h.is_self[h.indptr[2]] = True
            h.self_idx = np.flatnonzero(h.is_self)
        info = rt.HoodInfo(h)
        np.testing.assert_array_equal(info.self_src, rows[info.self_idx])
        selfs = np.bincount(info.self_src, minlength=4)
        np.testing.assert_array_equal(info.has_other, (np.diff(h.indptr) - selfs) > 0)
    # a plain Neighbourhood (no self_idx): searched, as before
    h, rows = _hood([2, 3], [1, 0], cls=Neighbourhood)
    info = rt.HoodInfo(h)
    np.testing.assert_array_equal(info.self_src, [0, 1])
    np.testing.assert_array_equal(info.has_other, [True, True])


def _specials(rng, n):
    sp = np.array([0.0, -0.0, np.inf, -np.inf, 5e-324, 1e-160, 1e160, 1.0, -3.5,
                   2.2250738585072014e-308])
    return np.concatenate([rng.choice(sp, (200, 2)),
                           rng.normal(size=(n, 2)) * 10.0 ** rng.integers(-170, 170, (n, 1))])


@pytest.mark.skipif("numba" not in available(), reason="numba not installed")
def test_compiled_ranges_are_numpys_bits_and_kept_with_the_vectors():
    from types import SimpleNamespace

    from proto_ref.kernel.topology import norms
    from proto_ref.vm.backends.jit import hood_range

    rng = np.random.default_rng(3)
    m = SimpleNamespace(use_jit=True)
    vec = _specials(rng, 5000)
    h = KernelHood(n=1, indptr=np.array([0, len(vec)]), src=None, dst=np.zeros(len(vec), int),
                   vec=vec, lag=None, weight=None, is_self=np.zeros(len(vec), bool))
    h._memo = [None, None]
    r = hood_range(m, h)
    np.testing.assert_array_equal(r.view(np.int64), norms(vec).view(np.int64))
    assert hood_range(m, h) is r and h.range is r          # kept with the vectors
    # nans of both signs (the payload an addition keeps is numpy's): numpy's bits
    nan = np.float64(np.nan)
    h.vec = np.vstack([vec, [[nan, -nan], [-nan, nan], [nan, 1.0]]])
    np.testing.assert_array_equal(hood_range(m, h).view(np.int64),
                                  norms(h.vec).view(np.int64))
    # other layouts, and a batch below the kernels' size: numpy's own
    for v in (np.asfortranarray(vec), rng.normal(size=(50, 3))):
        h.vec = v
        np.testing.assert_array_equal(hood_range(m, h), norms(v))
    h.vec = vec.copy()
    np.testing.assert_array_equal(hood_range(SimpleNamespace(use_jit=False), h), r)


def test_a_kernel_hoods_pending_weights_are_written_when_first_read():
    h, rows = _hood([2, 3], [0, 1])
    w = h.weight
    made = []
    h.weights_at(np.array([0, 3]), lambda: made.append(1) or np.array([5.0, 7.0]))
    assert not made and w[0] == 1.0                 # nothing written until read
    np.testing.assert_array_equal(h.weight, [5.0, 1.0, 1.0, 7.0, 1.0])
    assert h.weight is w and made == [1]             # written once, in place
    h.weights_at(np.array([1]), lambda: np.array([9.0]))
    h.weight = np.zeros(5)                           # replaced: the pending write is void
    np.testing.assert_array_equal(h.weight, np.zeros(5))


def _lifting(h, rounds):
    """``rt.lift`` of one local over hood ``h`` in each of ``rounds`` fused
    rounds (a machine's fields as ``FusedMachine._prepare`` sets them)."""
    from types import SimpleNamespace

    info = rt.HoodInfo(h)
    bufs = [np.empty(h.n_edges), np.empty(h.n_edges)]
    m = SimpleNamespace(n=h.n, hood=h, hood_info=info, fused_rounds=0, buf=bufs.__getitem__)
    nan = np.float64(np.nan)
    v = np.array([1.5, -0.0, nan, -nan, np.inf, 5e-324, 3.0, -2.0][:h.n])
    v.view(np.int64)[2] |= 7            # (a nan with a payload of its own)
    got = []
    for r in range(rounds):
        m.fused_rounds = r
        got.append(rt.lift(m, v, 0))
        got.append(rt.lift(m, v, 1))    # (a second lift the same round)
    return v, info, [(x, x is bufs[0] or x is bufs[1]) for x in got]


def test_a_recurring_hood_lifts_by_its_degrees_with_the_gathers_bits():
    h, rows = _hood([3, 1, 4, 2, 5, 1, 2, 3], [0, 0, 2, 1, 4, 0, 1, 2])
    h.src = None                        # (a kernel hood's: derived from indptr if read)
    v, info, got = _lifting(h, 3)
    want = v.take(rows).view(np.int64)
    for x, _ in got:
        np.testing.assert_array_equal(x.view(np.int64), want)
    assert info.src_rows is True
    assert h._src is None and h._src_of is None   # by construction: never derived
    assert not any(b for _, b in got)             # (repeated from the first)


def test_observers_given_are_compared_once_and_others_gathered():
    deg = [3, 1, 4, 2]
    h, rows = _hood(deg, [0, 0, 2, 1], src=np.repeat(np.arange(4), deg))
    h._src_of = object()                        # (not derivable: compared)
    _, info, got = _lifting(h, 3)
    assert info.src_rows is True
    # the first round's lifts gather into the buffers (the hood may never
    # recur: not compared), later ones repeat
    assert [b for _, b in got] == [True, True, False, False, False, False]
    # observers that are not the rows of indptr (outside Neighbourhood's
    # contract): the gather by src, as the interpreter's
    odd = rows[::-1].copy()
    h, _ = _hood(deg, [0, 0, 2, 1], src=odd)
    v, info, got = _lifting(h, 3)
    assert info.src_rows is False
    for x, buffered in got:
        np.testing.assert_array_equal(x.view(np.int64), v.take(odd).view(np.int64))
        assert buffered
