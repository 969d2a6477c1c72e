"""Tuple primitives, null, and the higher-order fold and map."""

import numpy as np
import pytest

from proto_ref.language.primitives import PrimitiveShapeError, lookup
from proto_ref.runtime import symbol_code

from .conftest import call, plain, vec


def test_construction_and_length():
    t = call("tup", 1, 2, 3)
    assert plain(t) == ([1], [2], [3])
    assert lookup("tuple") is lookup("tup")
    assert call("tup") == () and call("nul-tup") == ()
    assert plain(call("len", t)) == [3]
    assert float(call("len", ())) == 0.0


def test_access():
    t = vec(10, 20, 30)
    assert plain(call("elt", t, 0)) == [10]
    assert plain(call("elt", t, 2)) == [30]
    assert plain(call("elt", t, 1.7)) == [20]          # truncated like C
    assert plain(call("1st", t)) == [10]
    assert plain(call("2nd", t)) == [20]
    assert plain(call("3rd", t)) == [30]


@pytest.mark.parametrize("name,args", [
    ("elt", (vec(1, 2), 2)), ("elt", (vec(1, 2), -1)), ("elt", ((), 0)),
    ("elt", (5, 0)), ("3rd", (vec(1, 2),)), ("1st", ((),)), ("len", (4,)),
    ("elt", (vec(1, 2), np.array([0.0, 1.0]))),       # not a constant index
])
def test_access_errors(name, args):
    with pytest.raises(PrimitiveShapeError):
        call(name, *args)


def test_slice():
    t = vec(1, 2, 3, 4)
    assert plain(call("slice", t, 1, 3)) == ([2], [3])
    assert plain(call("slice", t, 2, 99)) == ([3], [4])
    assert call("slice", t, 3, 1) == ()


def test_null_is_shaped_like_its_argument():
    assert plain(call("null", 7)) == [0]
    assert plain(call("null", (np.array([3.0]), vec(1, 2)))) == ([0], ([0], [0]))
    assert call("null", ()) == ()


def test_find_and_position():
    t = vec(5, 7, 5)
    assert plain(call("find", 7, t)) == [1]
    assert plain(call("find", 6, t)) == [0]
    assert plain(call("position", 5, t)) == [0]
    assert plain(call("position", 7, t)) == [1]
    assert plain(call("position", 6, t)) == [-1]
    assert plain(call("position", 1, ())) == [-1]
    nested = (np.array([1.0]), vec(1, 2))
    assert plain(call("position", vec(1, 2), nested)) == [1]   # kinds differ → unequal


def test_position_is_per_row():
    x = np.array([5.0, 7.0, 0.0])
    t = (np.array([5.0, 5.0, 5.0]), np.array([7.0, 7.0, 7.0]))
    assert call("position", x, t).tolist() == [0, 1, -1]


def test_assoc_finds_the_first_matching_pair():
    stop, go = symbol_code("stop"), symbol_code("go")
    table = (vec(stop, 1), vec(go, 2), vec(go, 3))
    assert plain(call("assoc", go, table)) == ([go], [2])
    assert plain(call("assoc", symbol_code("other"), table)) == ([0], [0])
    assert call("assoc", go, ()) == ()
    with pytest.raises(PrimitiveShapeError):
        call("assoc", go, vec(1, 2))


def test_fold_and_map_take_python_callables():
    add = lookup("+").impl
    t = vec(1, 2, 3)
    assert plain(call("fold", add, 10, t)) == [16]
    assert plain(call("fold", add, 10, ())) == [10]
    sub = lookup("-").impl
    assert plain(call("fold", sub, 0, t)) == [-6]          # ((0-1)-2)-3
    assert plain(call("map", lookup("neg").impl, t)) == ([-1], [-2], [-3])
    assert call("map", lookup("neg").impl, ()) == ()
