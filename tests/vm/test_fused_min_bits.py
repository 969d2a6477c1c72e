"""The fused backend's minimum summary by the values' bits (fused_rt._min_by_bits)
gives numpy's float minimum.reduceat bits, or declines."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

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


def _row_machine(deg, self_at):
    h, _ = _hood(deg, self_at)
    e = h.n_edges
    return SimpleNamespace(n=h.n, n_edges=e, hood=h, hood_info=rt.HoodInfo(h), fused_rounds=0,
                           _uniform={}, _bits_skip={}, _folds={}, _least={}, buf=[np.empty(e) for _ in range(2)].__getitem__,
                           bool_buf=[np.empty(e, dtype=bool)].__getitem__)


_CMPS = [(np.less, False), (np.less_equal, False), (np.greater, True), (np.greater_equal, True)]


def test_a_row_comparison_is_the_lifted_comparisons_summary():
    rng = np.random.default_rng(11)
    # (nans without their sign bit are below nothing, and taken)
    pools = [np.array([0.0, 1.0, 2.0, 3.5, np.inf, 5e-324, np.nan]), _SPECIALS]
    took = 0
    for trial in range(400):
        deg = rng.integers(1, 7, rng.integers(1, 30))
        m = _row_machine(deg, [rng.integers(d) for d in deg])
        e, n = m.n_edges, m.n
        x = _values(rng, e, pools[trial % 2])
        d = _values(rng, n, _SPECIALS if trial % 3 else pools[0])
        ufunc, left = _CMPS[trial % 4]
        how = ("max", "any")[trial // 4 % 2]
        plus = bool(trial // 8 % 2)
        # the general path: the local lifted, compared, the bool summary
        m2 = _row_machine(deg, [0] * len(deg))
        m2.hood, m2.hood_info = m.hood, m.hood_info
        u = rt.lift_uniform(m2, d, 0)
        a, b = (u, x) if left else (x, u)
        bv, fv = rt.compare_bool(m2, 0, ufunc, None, a, b)
        want = rt.summary_bool(m2, how, plus, bv, None, None, fv).view(np.int64)
        fast = rt._below(m, how, plus, True, ufunc, x.copy(), d)
        if fast is not None:
            took += 1
            np.testing.assert_array_equal(fast.view(np.int64), want)
        got = rt.summary_row(m, how, plus, True, 0, 1, ufunc, None, left, x.copy(), d, None, None)
        np.testing.assert_array_equal(got.view(np.int64), want)
    assert 100 < took < 400
    # a row with only its self edge, or only nans besides: nothing below +inf
    m = _row_machine([1, 2, 3], [0, 0, 1])
    x = np.array([np.inf, 1.0, np.inf, np.nan, np.inf, np.nan])
    for how, want in (("any", [0.0, 1.0, 0.0]), ("max", [-np.inf, 1.0, 0.0])):
        got = rt._below(m, how, True, True, np.less_equal, x.copy(), np.full(3, np.inf))
        assert got.tolist() == want


@pytest.mark.parametrize("text, fast", [
    # a field below a local, every kind of row summary, a row without neighbours
    ("(tup (max-hood+ (<= (+ (nbr (1st (coord))) (nbr-range)) (2nd (coord)))) "
    "(any-hood (< (nbr-range) (1st (coord)))) (max-hood (>= (2nd (coord)) (nbr (1st (coord))))) "
    "(any-hood+ (> (1st (coord)) (+ (nbr (2nd (coord))) (nbr-range)))))", True),
    # infinities of both signs in the local, a uniform one
    ("(tup (max-hood+ (<= (+ (nbr (/ 1 0)) (nbr-range)) (/ 1 (- (1st (coord)) 0.5)))) "
     "(any-hood (< (nbr (2nd (coord))) 0.5)))", True),
    # negative values and nans in the field: declined
    ("(tup (max-hood+ (< (+ (nbr (- (1st (coord)) 0.5)) (nbr-range)) 0.1)) "
     "(max-hood+ (<= (+ (nbr (/ 0 (- (1st (coord)) (1st (coord))))) (nbr-range)) 1)))", False),
])
def test_row_comparisons_are_the_interpreters(text, fast, monkeypatch):
    from .test_fused_reuse import _ideal_runs

    calls = []
    below = rt._below
    monkeypatch.setattr(rt, "_below", lambda *a: calls.append(r := below(*a)) or r)
    _ideal_runs(text)
    assert calls and any(c is not None for c in calls) == fast


def _fold_machine(deg, self_at):
    m = _row_machine(deg, self_at)
    m.__dict__.update(_inv_last={}, _invariants={}, _pairs={}, _folds={}, _least={},
                      _off_self={})
    return m


def test_a_row_comparison_of_a_fold_is_read_off_its_first_steps_minima():
    """(max/any-hood+ (<= (+ a b u) d)) with (min-hood+ (+ a b)) found by the
    bits: each row's least a + b plus u's one value off the self edges, the
    bits of the comparisons made edge by edge."""
    rng = np.random.default_rng(5)
    took = 0
    for trial in range(200):
        deg = rng.integers(1, 7, rng.integers(1, 25))
        m = _fold_machine(deg, [rng.integers(d) for d in deg])
        e, n = m.n_edges, m.n
        a = rng.choice([0.0, 1.0, 2.5, 1e300, np.inf, 5e-324], e)
        b = rng.choice([0.0, 0.5, 3.0, 1e300], e)
        c = rng.choice([0.0, -0.0, 0.5, -0.75, -1e300, 5e-324, 1e-17, np.inf])
        u = np.full(e, c)
        u[m.hood_info.self_idx] = rng.choice([0.0, np.nan, -7.0])
        u.flags.writeable = trial % 2 == 1      # (a kept operand, or a uniform float)
        operand = u if trial % 2 else np.float64(c)
        d = rng.choice([0.0, 1.0, 2.0, 3.5, np.inf, -1.0, np.nan, 1e300], n)
        ufunc = (np.less, np.less_equal)[trial % 2 // 1 ^ trial // 2 % 2]
        how = ("max", "any")[trial // 4 % 2]
        m.fused_rounds = trial
        p_buf, x_buf = np.empty(e), np.empty(e)
        if type(operand) is np.ndarray:
            operand.flags.writeable = False
        x = rt.arith_edges(m, 0, np.add, None, x_buf, a, b, operand, partial=p_buf)
        want_x = x.copy()
        p = rt.arith_edges(m, 1, np.add, None, np.empty(e), a, b)
        assert p is p_buf                        # (the fold's first step)
        rt.summary(m, np.minimum, np.inf, True, True, None, p, None, 2)
        fast = rt._below_by_fold(m, how, ufunc, x, d)
        # the comparisons edge by edge, the bool summary
        bv = ufunc(want_x, np.repeat(d, deg))
        bv[m.hood_info.self_idx] = False
        hit = np.logical_or.reduceat(bv, m.hood_info.starts)
        want = hit.astype(float)
        if how == "max" and m.hood_info.no_other is not None:
            want[m.hood_info.no_other] = -np.inf
        if fast is not None:
            took += 1
            np.testing.assert_array_equal(fast.view(np.int64), want.view(np.int64))
        if not np.isfinite(c):
            assert fast is None
    assert took > 100


@pytest.mark.parametrize("text, fast", [
    ("(distance-to (< (1st (coord)) 0.3))", True),
    # a negative uniform last operand; a varying one; an infinite one
    ("(let ((x (1st (coord)))) (tup (max-hood+ (<= (+ (nbr x) (nbr-range) (- 0 (dt))) "
     "(2nd (coord)))) (min-hood+ (+ (nbr x) (nbr-range)))))", True),
    ("(let ((x (1st (coord)))) (tup (max-hood+ (< (+ (nbr x) (nbr-range) (nbr (2nd (coord)))) "
     "0.5)) (min-hood+ (+ (nbr x) (nbr-range)))))", False),
    ("(let ((x (1st (coord)))) (tup (any-hood+ (<= (+ (nbr x) (nbr-range) (/ 1 0)) "
     "(2nd (coord)))) (min-hood+ (+ (nbr x) (nbr-range)))))", False),
])
def test_row_comparisons_of_folds_are_the_interpreters(text, fast, monkeypatch):
    from proto_ref.kernel import engine
    from proto_ref.language.loader import parse

    from .helpers import make_medium
    from .test_backends import assert_same_runs

    calls = []
    by_fold = rt._below_by_fold
    monkeypatch.setattr(rt, "_below_by_fold", lambda *a: calls.append(r := by_fold(*a)) or r)
    medium = make_medium(40, 2)

    def run(b, rounds=6):
        k = engine.build_kernel(parse(text), medium, platform="ideal", backend=b,
                                rng=np.random.default_rng(1), record="all")
        out = k.run(rounds)
        m = k.executor.machine
        assert getattr(m, "fallbacks", 0) == 0
        # the fold's last step left to the summary (made by it where it declines)
        assert b == "interp" or "defer=True" in m.fused_source
        return out
    # (the fused code's: numba's emits each line where it stands, its kernels
    # fold these summaries themselves)
    assert_same_runs(lambda: run("interp"), lambda: run("fused"))
    assert calls and any(c is not None for c in calls) == fast


def test_the_steps_records_do_not_gather(monkeypatch):
    """A batch in blocks, round after round: the folds' and minima's records
    (read only in their own step) hold one step's, the operands' looks none."""
    from proto_ref.kernel import engine, topology
    from proto_ref.language.loader import parse

    from .helpers import make_medium

    small = topology.block_bounds
    monkeypatch.setattr(topology, "block_bounds", lambda indptr, block_edges=0: small(indptr, 90))
    k = engine.build_kernel(parse("(distance-to (< (1st (coord)) 0.3))"), make_medium(40, 2),
                            platform="ideal", backend="fused", rng=np.random.default_rng(1))
    k.run(8)
    m = k.executor.machine
    assert m.fused_rounds > 20 and m.fallbacks == 0
    assert len(m._folds) <= 2 and len(m._least) <= 2     # ("step" and this step's one)
    assert all(type(v[0]).__name__ == "ReferenceType" for v in m._off_self.values())
