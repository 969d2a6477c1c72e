"""Comparison (lexicographic, padded), logic and mux."""

import math

import numpy as np
import pytest

from proto_ref.language.primitives import PrimitiveShapeError
from proto_ref.runtime import symbol_code

from .conftest import call, plain, vec

inf, nan = math.inf, math.nan


@pytest.mark.parametrize("name,a,b,expected", [
    ("=", 1, 1, 1), ("=", 1, 2, 0), ("=", nan, nan, 0), ("=", inf, inf, 1),
    ("<", 1, 2, 1), ("<", 2, 1, 0), ("<", nan, 1, 0), (">", inf, 1e300, 1),
    ("<=", 2, 2, 1), ("<=", nan, nan, 0), (">=", 1, 2, 0), (">=", -inf, -inf, 1),
])
def test_scalar_comparison(name, a, b, expected):
    assert plain(call(name, a, b)) == [expected]


@pytest.mark.parametrize("name,a,b,expected", [
    ("=", vec(1, 2), vec(1, 2), 1),
    ("=", vec(1, 2), vec(1, 2, 0), 1),       # missing elements are zeros
    ("=", vec(1, 2), vec(1, 2, 3), 0),
    ("=", vec(), vec(0, 0), 1),
    ("<", vec(1, 2), vec(1, 3), 1),
    ("<", vec(1, 2), vec(2, 0), 1),          # first element decides
    ("<", vec(2, 0), vec(1, 9), 0),
    ("<", vec(1, 2), vec(1, 2), 0),
    ("<", vec(1), vec(1, 1), 1),             # (1) is (1 0)
    ("<", vec(1), vec(1, -1), 0),
    (">", vec(1), vec(1, -1), 1),
    ("<=", vec(1, 2), vec(1, 2), 1),
    ("<=", vec(1, 3), vec(1, 2), 0),
    (">=", vec(0, 0), vec(), 1),
])
def test_lexicographic_vectors(name, a, b, expected):
    assert plain(call(name, a, b)) == [expected]


def test_symbols_compare_by_identity():
    stop, go = symbol_code("stop"), symbol_code("go")
    assert plain(call("=", stop, stop)) == [1]
    assert plain(call("=", stop, go)) == [0]


def test_scalar_against_tuple_is_a_shape_error():
    for name in ("=", "<", ">=", "max"):
        with pytest.raises(PrimitiveShapeError):
            call(name, 1, vec(1))


def test_min_max_of_vectors_are_lexicographic():
    assert plain(call("max", vec(1, 5), vec(2, 0))) == ([2], [0])
    assert plain(call("min", vec(1, 5), vec(2, 0), vec(1, 4))) == ([1], [4])
    assert plain(call("min", vec(1), vec(1, -1))) == ([1], [-1])


@pytest.mark.parametrize("name,args,expected", [
    ("is-zero", (0,), 1), ("is-zero", (-0.0,), 1), ("is-neg", (-1,), 1),
    ("is-neg", (0,), 0), ("is-pos", (inf,), 1), ("not", (0,), 1), ("not", (2,), 0),
    ("xor", (1, 0), 1), ("xor", (1, 3), 0), ("muxand", (1, 2, 0), 0),
    ("muxand", (1, 2), 1), ("muxor", (0, 0), 0), ("muxor", (0, 5), 1),
    ("all", (1, 2, 7), 7),
])
def test_logic(name, args, expected):
    assert plain(call(name, *args)) == [expected]


def test_mux_selects_per_row_and_tuples_elementwise():
    test = np.array([1.0, 0.0, 1.0])
    a, b = np.array([1.0, 2, 3]), np.array([10.0, 20, 30])
    assert call("mux", test, a, b).tolist() == [1, 20, 3]
    va = (a, a * 2)
    vb = (b, b * 2)
    out = call("mux", test, va, vb)
    assert plain(out) == ([1, 20, 3], [2, 40, 6])
    assert plain(call("mux", test, (a,), vb)) == ([1, 20, 3], [0, 40, 0])
    with pytest.raises(PrimitiveShapeError):
        call("mux", test, a, va)


def test_booleans_are_canonical_floats():
    out = call("<", np.array([1.0, 3.0]), np.array([2.0, 2.0]))
    assert out.dtype == np.float64 and out.tolist() == [1.0, 0.0]
