"""Vector primitives."""

import math

import numpy as np
import pytest

from proto_ref.language.primitives import PrimitiveShapeError

from .conftest import call, plain, vec


def test_vdot_and_vlen():
    assert plain(call("vdot", vec(1, 2, 3), vec(4, 5, 6))) == [32]
    assert plain(call("vdot", vec(1, 2), vec(4, 5, 6))) == [14]
    assert plain(call("vlen", vec(3, 4))) == [5]
    assert plain(call("vlen", vec(math.inf, 0))) == [math.inf]


def test_vlen_of_the_empty_tuple_is_zero():
    assert float(call("vlen", ())) == 0.0


def test_normalize_keeps_the_zero_vector():
    assert plain(call("normalize", vec(3, 4))) == ([0.6], [0.8])
    assert plain(call("normalize", vec(0, 0))) == ([0], [0])
    rows = (np.array([0.0, 2.0]), np.array([0.0, 0.0]))
    assert plain(call("normalize", rows)) == ([0, 1], [0, 0])


def test_polar_and_rect():
    x, y = plain(call("polar-to-rect", vec(2, math.pi / 2)))
    assert x == pytest.approx([0], abs=1e-15) and y == pytest.approx([2])
    r, th = plain(call("rect-to-polar", vec(-1, 0)))
    assert r == [1] and th == pytest.approx([math.pi])
    r, th = plain(call("rect-to-polar", vec(0, 0)))
    assert r == [0] and th == [0]


def test_rotate_2d_and_3d():
    x, y = plain(call("rotate", math.pi / 2, vec(1, 0)))
    assert x == pytest.approx([0], abs=1e-15) and y == pytest.approx([1])
    x, y, z = plain(call("rotate", math.pi, vec(1, 2, 7)))
    assert x == pytest.approx([-1]) and y == pytest.approx([-2]) and z == [7]
    x, y = plain(call("rotate", math.pi / 2, vec(1)))
    assert y == pytest.approx([1])


@pytest.mark.parametrize("name,args", [
    ("vlen", (3,)), ("vdot", (vec(1), 2)), ("normalize", (1,)),
    ("polar-to-rect", (vec(1, 2, 3),)), ("rect-to-polar", (vec(1, 2, 3),)),
    ("rotate", (1, vec(1, 2, 3, 4))), ("rotate", (vec(1), vec(1, 2))),
])
def test_vector_shape_errors(name, args):
    with pytest.raises(PrimitiveShapeError):
        call(name, *args)
