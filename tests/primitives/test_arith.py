"""Arithmetic on scalars and vectors, with MIT Proto's edge cases."""

import math

import numpy as np
import pytest

from proto_ref.language.primitives import PrimitiveShapeError

from .conftest import call, plain, vec

inf, nan = math.inf, math.nan


@pytest.mark.parametrize("name,args,expected", [
    ("+", (1, 2, 3.5), 6.5),
    ("+", (inf, 1), inf),
    ("-", (10, 3, 2), 5),
    ("-", (4,), -4),
    ("*", (2, 3, 4), 24),
    ("/", (1, 0), inf),
    ("/", (-1, 0), -inf),
    ("/", (8, 2, 2), 2),
    ("/", (4,), 0.25),
    ("neg", (2.5,), -2.5),
    ("mod", (-7, 3), 2),
    ("mod", (7, -3), 1),
    ("mod", (7, 3), 1),
    ("mod", (-7, -3), 2),
    ("mod", (6, 3), 0),
    ("mod", (2.5, 1), 0.5),
    ("rem", (-7, 3), -1),
    ("rem", (7, -3), 1),
    ("pow", (2, 10), 1024),
    ("pow", (4, 0.5), 2),
    ("exp", (0,), 1),
    ("log", (math.e,), 1),
    ("log", (0,), -inf),
    ("log10", (1000,), 3),
    ("logn", (8, 2), 3),
    ("floor", (-1.5,), -2),
    ("ceil", (-1.5,), -1),
    ("round", (0.5,), 1),
    ("round", (-0.5,), -1),
    ("round", (2.5,), 3),
    ("round", (0.49999999999999994,), 0),
    ("round", (inf,), inf),
    ("abs", (-3,), 3),
    ("sqrt", (9,), 3),
    ("max", (1, 5, 3), 5),
    ("min", (1, -5, 3), -5),
    ("max", (-inf, 2), 2),
    ("denormalize", (0.25, 10, 20), 12.5),
    ("denormalizeN", (0.5, 4), 2),
    ("denormalizeN", (1.0, 4), 3),
    ("denormalizeN", (-0.1, 4), 0),
    ("atan2", (1, 0), math.pi / 2),
    ("atan2", (0, -1), math.pi),
    ("sin", (math.pi / 2,), 1),
    ("cos", (0,), 1),
    ("tan", (0,), 0),
    ("asin", (1,), math.pi / 2),
    ("acos", (1,), 0),
    ("sinh", (0,), 0),
    ("cosh", (0,), 1),
    ("tanh", (inf,), 1),
    ("asinh", (0,), 0),
    ("acosh", (1,), 0),
    ("atanh", (1,), inf),
])
def test_scalar(name, args, expected):
    assert plain(call(name, *args)) == pytest.approx([expected])


@pytest.mark.parametrize("name,args", [
    ("/", (0, 0)), ("mod", (1, 0)), ("rem", (1, 0)), ("sqrt", (-1,)),
    ("log", (-1,)), ("asin", (2,)), ("acosh", (0.5,)), ("+", (inf, -inf)),
    ("+", (nan, 1)), ("max", (nan, 1)), ("*", (0, inf)),
])
def test_nan_flows_silently(name, args):
    with np.errstate(all="raise"):      # the impls must silence numpy themselves
        assert math.isnan(plain(call(name, *args))[0])


def test_rows_are_independent():
    x = np.array([-7.0, 7.0, 5.0])
    d = np.array([3.0, -3.0, 0.0])
    out = call("mod", x, d)
    assert out[:2].tolist() == [2.0, 1.0] and math.isnan(out[2])


def test_mod_never_returns_the_divisor():
    out = call("mod", -1e-20, 3)
    assert 0 <= out[0] < 3


def test_vector_sum_pads_shorter_with_zeros():
    assert plain(call("+", vec(1, 2), vec(10, 20, 30))) == ([11], [22], [30])
    assert plain(call("-", vec(1, 2, 3), vec(1))) == ([0], [2], [3])
    assert plain(call("-", vec(1, -2))) == ([-1], [2])
    assert plain(call("+", vec(), vec(1, 2))) == ([1], [2])
    assert call("+", (), ()) == ()


def test_scaling_a_vector():
    assert plain(call("*", 2, vec(1, 2))) == ([2], [4])
    assert plain(call("*", vec(1, 2), 3)) == ([3], [6])
    assert plain(call("*", 2, vec(1, 2), 0.5)) == ([1], [2])
    assert plain(call("/", vec(2, 4), 2)) == ([1], [2])
    assert plain(call("neg", vec(1, -2))) == ([-1], [2])
    assert plain(call("abs", vec(-1, 2))) == ([1], [2])


@pytest.mark.parametrize("name,args", [
    ("+", (vec(1, 2), 3)), ("-", (3, vec(1))), ("*", (vec(1), vec(2))),
    ("/", (2, vec(1, 2))), ("sqrt", (vec(4),)), ("mod", (vec(1), 2)),
    ("atan2", (vec(1), 1)),
])
def test_impossible_shapes_raise(name, args):
    with pytest.raises(PrimitiveShapeError):
        call(name, *args)


def test_nested_tuples_add_elementwise():
    a = (np.array([1.0]), vec(1, 2))
    b = (np.array([2.0]), vec(10))
    assert plain(call("+", a, b)) == ([3], ([11], [2]))
