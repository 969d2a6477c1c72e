"""Reference motion: points move as matter, capped, inside walls."""

import numpy as np

from proto_ref.semantics.motion import Motion, cap_speed, keep_inside, velocity_columns
from proto_ref.space.manifold import Box

from .helpers import trace


def test_points_move_with_velocity_over_one_period():
    tr = trace("(mov (tup 1 0.5))", rounds=2, motion=Motion())
    assert np.allclose(tr.rounds[0].positions[:, 0], [1.0, 2.0, 3.0])
    assert np.allclose(tr.rounds[1].positions, [[2, 1], [3, 1], [4, 1]])


def test_speed_is_capped():
    v = cap_speed(np.array([[3.0, 4.0], [0.1, 0.0]]), 1.0)
    assert np.allclose(v, [[0.6, 0.8], [0.1, 0.0]])


def test_walls_stop_points_inside_the_manifold():
    box = Box([-1.0, -1.0], [2.5, 1.0])
    tr = trace("(mov (tup 1 0))", rounds=3, motion=Motion(manifold=box))
    x = tr.final.positions[:, 0]
    assert np.all(x <= 2.5) and np.all(x > 2.49)


def test_keep_inside_moves_as_far_as_allowed():
    box = Box([0.0, 0.0], [1.0, 1.0])
    out = keep_inside(box, np.array([[0.5, 0.5]]), np.array([[1.0, 0.0]]))
    assert 0.999 < out[0, 0] <= 1.0 and out[0, 1] == 0.5


def test_velocity_elements_missing_are_zero_and_extra_ignored():
    v = velocity_columns((np.array([1.0]), np.array([2.0]), np.array([3.0])), 2, 1)
    assert v.tolist() == [[1.0, 2.0]]
    assert velocity_columns((np.array([1.0]),), 3, 1).tolist() == [[1.0, 0.0, 0.0]]


def test_neighbourhoods_follow_the_points():
    # Point 0 moves away from the others: after two rounds it hears nobody.
    src = "(tup (mov (if (= (mid) 0) (tup -1 0) (tup 0 0))) (sum-hood (nbr 1)))"
    tr = trace(src, rounds=3, motion=Motion())
    assert np.asarray(tr.final.value[1]).tolist() == [1.0, 2.0, 2.0]


def test_undriven_points_stand_still():
    tr = trace("(if (= (mid) 1) (mov (tup 1 0)) (tup 0 0))", rounds=1, motion=Motion())
    assert tr.final.positions[:, 0].tolist() == [0.0, 2.0, 2.0]
