"""Property checks against brute-force Python models (hypothesis)."""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from proto_ref.language.primitives import lookup

from .conftest import make_hood

finite = st.floats(-1e6, 1e6, allow_nan=False)
small = st.integers(-3, 3).map(float)          # ties exercise lexicographic order


@given(st.floats(-1e9, 1e9, allow_nan=False), finite.filter(lambda d: abs(d) > 1e-3))
def test_mod_is_in_zero_to_abs_divisor(x, d):
    r = float(lookup("mod").impl(np.array([x]), np.array([d]))[0])
    assert 0.0 <= r < abs(d)
    assert math.isclose(r, x % abs(d), rel_tol=1e-9, abs_tol=1e-6) or \
        math.isclose(abs(r - x % abs(d)), abs(d), rel_tol=1e-9)


@given(st.lists(small, min_size=0, max_size=4), st.lists(small, min_size=0, max_size=4))
def test_comparisons_match_padded_python_tuples(a, b):
    n = max(len(a), len(b))
    pa, pb = tuple(a + [0.0] * (n - len(a))), tuple(b + [0.0] * (n - len(b)))
    va = tuple(np.array([x]) for x in a)
    vb = tuple(np.array([x]) for x in b)
    for name, op in (("<", lambda x, y: x < y), (">", lambda x, y: x > y),
                     ("<=", lambda x, y: x <= y), (">=", lambda x, y: x >= y),
                     ("=", lambda x, y: x == y)):
        assert bool(np.atleast_1d(lookup(name).impl(va, vb))[0]) == op(pa, pb), name
    if a and b:
        mn = lookup("min").impl(va, vb)
        assert tuple(float(x[0]) for x in mn) + (0.0,) * (n - len(mn)) == min(pa, pb)


@st.composite
def hoods(draw):
    n = draw(st.integers(1, 6))
    lists = []
    for i in range(n):
        others = draw(st.lists(st.integers(0, n - 1), max_size=5))
        pos = draw(st.integers(0, len(others)))
        lists.append(others[:pos] + [i] + others[pos:])   # self anywhere in CSR order
    e = sum(len(l) for l in lists)
    weight = draw(st.lists(st.floats(0, 10), min_size=e, max_size=e))
    valid = draw(st.lists(st.booleans(), min_size=e, max_size=e))
    x = draw(st.lists(small, min_size=e, max_size=e))
    y = draw(st.lists(small, min_size=e, max_size=e))
    return lists, np.array(weight), np.array(valid, dtype=bool), np.array(x), np.array(y)


def _segments(lists):
    start = 0
    for i, l in enumerate(lists):
        yield i, range(start, start + len(l))
        start += len(l)


@given(hoods())
def test_summaries_match_a_per_point_model(h):
    lists, w, valid, x, y = h
    hood = make_hood(lists, weight=w)
    res = {name: lookup(name).impl(x, hood, valid) for name in
           ("min-hood", "max-hood", "min-hood+", "sum-hood", "int-hood")}
    tmin = lookup("min-hood").impl((x, y), hood, valid)
    tmax = lookup("max-hood+").impl((x, y), hood, valid)
    fold = lookup("fold-hood*").impl(lambda acc, v: acc * 7 + v, np.zeros(hood.n),
                                     x, hood, valid)
    for i, seg in _segments(lists):
        ok = [k for k in seg if valid[k]]
        plus = [k for k in ok if lists[i][k - seg.start] != i]
        assert res["min-hood"][i] == min((x[k] for k in ok), default=math.inf)
        assert res["max-hood"][i] == max((x[k] for k in ok), default=-math.inf)
        assert res["min-hood+"][i] == min((x[k] for k in plus), default=math.inf)
        assert res["sum-hood"][i] == sum(x[k] for k in ok)
        assert math.isclose(res["int-hood"][i], sum(x[k] * w[k] for k in ok), abs_tol=1e-9)
        assert (tmin[0][i], tmin[1][i]) == min(((x[k], y[k]) for k in ok),
                                               default=(math.inf, math.inf))
        assert (tmax[0][i], tmax[1][i]) == max(((x[k], y[k]) for k in plus),
                                               default=(-math.inf, -math.inf))
        acc = 0.0
        for k in ok:
            acc = acc * 7 + x[k]
        assert fold[i] == acc
