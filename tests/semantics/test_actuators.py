"""The one conflict rule: per point, the deepest actuation wins; among
equally deep ones the rightmost. Undriven actuators read their null value."""

import numpy as np

from .helpers import trace


def _green(src, **kw):
    value, driven = trace(src, **kw).final.actuators["green"]
    return np.asarray(value).tolist(), np.asarray(driven).tolist()


def test_deeper_actuation_wins():
    value, driven = _green("(green (+ 1 (green 2)))")
    assert value == [2.0] * 3 and driven == [True] * 3


def test_rightmost_wins_at_equal_depth():
    assert _green("(tup (green 1) (green 2))")[0] == [2.0] * 3


def test_rule_applies_per_point_among_actuations_whose_domain_holds_it():
    # (green 7) is deeper (inside an if) and only drives point 0.
    assert _green("(tup (green 1) (if (= (mid) 0) (green 7) 0))")[0] == [7.0, 1.0, 1.0]
    assert _green("(tup (if (= (mid) 0) (green 7) 0) (green 1))")[0] == [7.0, 1.0, 1.0]


def test_undriven_points_read_null():
    value, driven = _green("(if (= (mid) 0) (green 4) 0)")
    assert value == [4.0, 0.0, 0.0] and driven == [True, False, False]


def test_actuator_returns_its_argument():
    assert trace("(green (+ 1 (mid)))").final.value.tolist() == [1.0, 2.0, 3.0]


def test_mov_is_padded_to_its_null_shape():
    value, _ = trace("(mov (tup 1))").final.actuators["mov"]
    assert [np.asarray(c).tolist() for c in value] == [[1.0] * 3, [0.0] * 3, [0.0] * 3]
