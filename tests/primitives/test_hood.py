"""Neighbourhood measures, summaries and folds over CSR edges."""

import math

import numpy as np
import pytest

from proto_ref.language.primitives import PrimitiveShapeError, lookup

from .conftest import make_hood, plain

inf = math.inf
# hood3 edges (CSR): point 0 → [0, 1], point 1 → [1, 0, 2], point 2 → [2]
V = np.array([3.0, 1.0, 4.0, 1.0, 5.0, 9.0])
ALL = np.ones(6, dtype=bool)


def summary(name, values, hood, valid=ALL):
    return lookup(name).impl(values, hood, np.asarray(valid, dtype=bool))


def test_measures(hood3):
    assert plain(lookup("nbr-range").impl(hood3)) == [0, 5, 0, 5, 1, 0]
    x, y = plain(lookup("nbr-vec").impl(hood3))
    assert x == [0, 3, 0, -3, 1, 0] and y == [0, 4, 0, -4, 0, 0]
    ang = lookup("nbr-angle").impl(hood3)
    assert ang[1] == pytest.approx(math.atan2(4, 3)) and ang[4] == 0
    assert lookup("nbr-bearing") is lookup("nbr-angle")
    assert plain(lookup("nbr-lag").impl(hood3)) == [0, .5, 0, .5, .25, 0]
    assert plain(lookup("is-self").impl(hood3)) == [1, 0, 1, 0, 0, 1]
    assert plain(lookup("infinitesimal").impl(hood3)) == [1, 2, 2, 1, 4, 4]


def test_scalar_summaries(hood3):
    assert plain(summary("min-hood", V, hood3)) == [1, 1, 9]
    assert plain(summary("max-hood", V, hood3)) == [3, 5, 9]
    assert plain(summary("sum-hood", V, hood3)) == [4, 10, 9]
    assert plain(summary("int-hood", V, hood3)) == [3 + 2, 8 + 1 + 20, 36]


def test_plus_variants_exclude_self(hood3):
    assert plain(summary("min-hood+", V, hood3)) == [1, 1, inf]
    assert plain(summary("max-hood+", V, hood3)) == [1, 5, -inf]
    b = np.array([1.0, 0, 1, 0, 0, 1])      # true exactly on self edges
    assert plain(summary("any-hood+", b, hood3)) == [0, 0, 0]
    assert plain(summary("all-hood+", b, hood3)) == [0, 0, 1]
    assert plain(summary("any-hood", b, hood3)) == [1, 1, 1]
    assert plain(summary("all-hood", b, hood3)) == [0, 0, 1]


def test_invalid_edges_do_not_count_and_empty_gives_identity(hood3):
    valid = np.array([1, 0, 1, 1, 0, 0], dtype=bool)   # point 2 has nothing
    assert plain(summary("min-hood", V, hood3, valid)) == [3, 1, inf]
    assert plain(summary("max-hood", V, hood3, valid)) == [3, 4, -inf]
    assert plain(summary("sum-hood", V, hood3, valid)) == [3, 5, 0]
    assert plain(summary("int-hood", V, hood3, valid)) == [3, 9, 0]
    assert plain(summary("any-hood", np.ones(6), hood3, valid)) == [1, 1, 0]
    assert plain(summary("all-hood", np.zeros(6), hood3, valid)) == [0, 0, 1]


def test_invalid_edge_holding_inf_or_nan_is_ignored(hood3):
    v = V.copy()
    v[1] = np.nan
    valid = np.array([1, 0, 1, 1, 1, 1], dtype=bool)
    assert plain(summary("int-hood", v, hood3, valid)) == [3, 29, 36]
    assert plain(summary("min-hood", v, hood3, valid)) == [3, 1, 9]


def test_tuple_min_hood_is_lexicographic(hood3):
    t = (np.array([1.0, 1, 2, 0, 2, 7]), np.array([5.0, 2, 0, 0, -1, 8]))
    assert plain(summary("min-hood", t, hood3)) == ([1, 0, 7], [2, 0, 8])
    assert plain(summary("max-hood", t, hood3)) == ([1, 2, 7], [5, 0, 8])
    assert plain(summary("max-hood+", t, hood3)) == ([1, 2, -inf], [2, -1, -inf])
    # nested tuples compare leaf by leaf in order
    nested = (t[0], (t[1],))
    assert plain(summary("min-hood", nested, hood3)) == ([1, 0, 7], ([2, 0, 8],))


def test_tuple_sums_are_elementwise(hood3):
    t = (V, 2 * V)
    assert plain(summary("sum-hood", t, hood3)) == ([4, 10, 9], [8, 20, 18])
    assert plain(summary("int-hood", t, hood3)) == ([5, 29, 36], [10, 58, 72])


def test_int_hood_of_one_is_the_neighbourhood_measure(hood3):
    assert plain(summary("int-hood", np.ones(6), hood3)) == [3, 7, 4]


def test_logical_summary_of_tuples_is_a_shape_error(hood3):
    with pytest.raises(PrimitiveShapeError):
        summary("any-hood", (V,), hood3)


def test_points_without_edges_and_trailing_empty_segments():
    hood = make_hood([[0, 1], [], []])          # not a real medium, a guard
    v = np.array([2.0, 3.0])
    assert plain(summary("min-hood", v, hood, [True, True])) == [2, inf, inf]
    assert plain(summary("sum-hood", v, hood, [True, True])) == [5, 0, 0]
    t = (v, v)
    assert plain(summary("min-hood", t, hood, [True, True])) == ([2, inf, inf], [2, inf, inf])


def test_fold_hood_in_csr_order(hood3):
    order = lambda acc, x: acc * 10 + x            # noqa: E731  digits show order
    out = lookup("fold-hood*").impl(order, np.zeros(3), V, hood3, ALL)
    assert plain(out) == [31, 415, 9]
    # MIT Proto's fold-hood-plus*: no base, the first value starts the fold
    # and the point itself is included.
    out = lookup("fold-hood-plus*").impl(order, V, hood3, ALL)
    assert plain(out) == [31, 415, 9]
    valid = np.array([1, 0, 1, 1, 0, 1], dtype=bool)
    out = lookup("fold-hood-plus*").impl(order, V, hood3, valid)
    assert plain(out) == [3, 41, 9]
    valid = np.array([1, 1, 0, 1, 1, 0], dtype=bool)
    out = lookup("fold-hood*").impl(order, np.full(3, 7.0), V, hood3, valid)
    assert plain(out) == [731, 715, 7]


def test_fold_hood_over_tuples(hood3):
    add = lookup("+").impl
    t = (V, -V)
    out = lookup("fold-hood*").impl(add, (np.zeros(3), np.zeros(3)), t, hood3, ALL)
    assert plain(out) == ([4, 10, 9], [-4, -10, -9])


def test_summaries_scale_without_python_loops_over_points():
    # 20000 points with 30 edges each: must finish quickly (vectorised)
    rng = np.random.default_rng(0)
    n, k = 20000, 30
    lists = [[i] + list(rng.integers(0, n, k - 1)) for i in range(n)]
    hood = make_hood(lists, vec=rng.normal(size=(n * k, 2)))
    v = rng.random(n * k)
    valid = rng.random(n * k) > 0.1
    import time
    t0 = time.perf_counter()
    mn = summary("min-hood", v, hood, valid)
    lex = summary("min-hood", (v, v), hood, valid)
    fold = lookup("fold-hood*").impl(np.minimum, np.full(n, np.inf), v, hood, valid)
    assert time.perf_counter() - t0 < 2.0
    assert np.array_equal(mn, fold) and np.array_equal(mn, lex[0])
