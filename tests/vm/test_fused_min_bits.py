"""The fused backend's minimum summary by the values' bits (fused_rt._min_by_bits)
gives numpy's float minimum.reduceat bits, or declines."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from proto_ref.vm.backends import fused_rt as rt

from .test_hood_info import _hood


def _machine(deg):
    h, _ = _hood(deg, [0 if d else None for d in deg])
    return SimpleNamespace(n=h.n, n_edges=h.n_edges, hood=h, hood_info=rt.HoodInfo(h),
                           _bits_skip={})


def _float_min(m, x):
    """The general path: numpy's float reduction over the rows (empty: +inf)."""
    info = m.hood_info
    out = np.full(m.n, np.inf)
    ne = np.diff(m.hood.indptr) > 0
    if ne.any():
        out[ne] = np.minimum.reduceat(x, m.hood.indptr[:-1][ne])
    return out


_SPECIALS = np.array([0.0, -0.0, np.inf, -np.inf, 5e-324, -5e-324, 1e-300, 1e300, 2.5, -2.5,
                      np.nan, -np.nan])


def _values(rng, e, pool):
    x = rng.choice(pool, e)
    nans = np.isnan(x)
    x.view(np.int64)[nans] |= rng.integers(1, 1 << 20, nans.sum())   # (payloads)
    return x


def test_the_bits_minimum_is_the_float_minimum_or_declines():
    rng = np.random.default_rng(7)
    positive = np.array([0.0, np.inf, 5e-324, 1e-300, 1e300, 2.5, 7.0, 3.0])
    took = declined = 0
    for trial in range(300):
        deg = rng.integers(0 if trial % 3 else 1, 9, rng.integers(1, 40))
        if deg.sum() == 0:
            continue
        m = _machine(deg)
        e = int(deg.sum())
        pool = positive if trial % 2 else _SPECIALS
        x = _values(rng, e, pool)
        if trial % 5 == 0:          # a negative or a nan in one row only
            x[rng.integers(e)] = rng.choice([-1.0, -0.0, np.nan, -np.nan])
        want = _float_min(m, x).view(np.int64)
        got = rt._min_by_bits(m, x, np.inf, None)
        summed = rt._reduce_segments(m, np.minimum, x, np.inf)
        np.testing.assert_array_equal(summed.view(np.int64), want)
        if got is None:
            declined += 1
        else:
            took += 1
            np.testing.assert_array_equal(got.view(np.int64), want)
    assert took > 50 and declined > 50


def test_declined_values_decline_exactly_and_a_site_skips_then_retries():
    m = _machine([3, 2])
    ok = np.array([4.0, 1.0, np.inf, 0.0, 2.0])
    assert rt._min_by_bits(m, ok, np.inf, 0).view(np.int64).tolist() == \
        np.array([1.0, 0.0]).view(np.int64).tolist()
    for bad in (-0.0, -1.0, np.nan, -np.nan):
        x = ok.copy()
        x[4] = bad
        assert rt._min_by_bits(m, x, np.inf, None) is None
    x[4] = np.nan
    assert rt._min_by_bits(m, x, np.inf, 0) is None
    assert m._bits_skip[0] == rt._BITS_SKIP
    for _ in range(rt._BITS_SKIP):                 # skipped, not looked at
        assert rt._min_by_bits(m, ok, np.inf, 0) is None
    assert rt._min_by_bits(m, ok, np.inf, 0) is not None
    assert rt._min_by_bits(m, ok, np.inf, 1) is not None   # (another site: its own)
