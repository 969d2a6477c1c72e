"""Closed-form answers: geodesics around obstacles, int-hood 1, gradients."""

import math

import numpy as np
import pytest

from proto_ref.language.errors import ScenarioError
from proto_ref.semantics import exact
from proto_ref.space import Ball, Box, Disk, Interval, Polygon, Union, with_obstacles

BOX = Box([0, 0], [100, 100])
WALL = Box([45, 0], [55, 70])
SPACE = with_obstacles(BOX, [WALL])


def test_euclidean_in_a_convex_manifold():
    pts = np.array([[25.0, 25.0], [25.0, 45.0], [0.0, 0.0]])
    d = exact.distance_to_region(pts, Disk([25, 25], 8), BOX)
    assert d == pytest.approx([0.0, 12.0, math.hypot(25, 25) - 8])


def test_geodesic_around_a_wall_by_hand():
    p = np.array([[80.0, 20.0], [60.0, 10.0], [50.0, 80.0]])
    src = np.array([[20.0, 20.0]])
    # over the top of the wall: via its corners (55, 70) and (45, 70)
    by_hand = [math.hypot(25, 50) + 10 + math.hypot(25, 50),
               math.hypot(5, 60) + 10 + math.hypot(25, 50),
               math.hypot(30, 60)]
    assert exact.distance_to_region(p, src, SPACE) == pytest.approx(by_hand)
    disk = exact.distance_to(SPACE, Disk([25, 25], 8), p[:1])
    assert disk == pytest.approx([math.hypot(25, 50) + 10 + math.hypot(20, 45) - 8])


def test_geodesic_around_a_hole_of_a_polygon():
    p = Polygon([[0, 0], [10, 0], [10, 10], [0, 10]], [[[4, 4], [6, 4], [6, 6], [4, 6]]])
    d = exact.distance_to_region(np.array([[8.0, 5.0]]), np.array([[2.0, 5.0]]), p)
    assert d == pytest.approx([2 * math.hypot(2, 1) + 2])


def test_inf_on_the_component_without_the_region():
    u = Union([Box([0, 0], [40, 40]), Box([60, 0], [100, 40])])
    d = exact.distance_to(u, Disk([10, 10], 5), np.array([[30.0, 30.0], [70.0, 10.0]]))
    assert d[0] == pytest.approx(math.hypot(20, 20) - 5) and d[1] == np.inf
    u3 = Union([Ball([0, 0, 0], 1), Ball([5, 0, 0], 1)])
    d3 = exact.distance_to_region(np.array([[0.5, 0, 0], [5, 0, 0]]), np.array([[0.0, 0, 0]]), u3)
    assert d3.tolist() == [0.5, np.inf]
    d1 = exact.distance_to_region(np.array([[1.0], [8.0]]), np.array([[0.0]]),
                                  Union([Interval(0, 3), Interval(5, 9)]))
    assert d1.tolist() == [1.0, np.inf]


def test_mask_regions_dilate_and_broadcast():
    pts = np.array([[10.0, 10.0], [20.0, 10.0], [90.0, 10.0], [70.0, 10.0]])
    mask = np.array([True, False, True, False])
    d = exact.distance_to_region(pts, mask, SPACE)
    assert d[:3] == pytest.approx([0.0, 10.0, 0.0])
    assert d[3] == pytest.approx(20.0)
    assert exact.dilate(pts, mask, SPACE, 15.0).tolist() == [True, True, True, False]
    vals = exact.broadcast(pts, mask, np.array([1.0, 0.0, 2.0, 0.0]), SPACE)
    assert vals.tolist() == [1.0, 1.0, 2.0, 2.0]


def test_geodesic_never_shorter_than_euclid_and_fast_enough():
    pts = SPACE.sample(3000, np.random.default_rng(0))
    g = exact.distance_to(SPACE, Disk([25, 25], 8), pts)
    e = exact.distance_to(BOX, Disk([25, 25], 8), pts)
    assert np.all(g >= e - 1e-9) and np.isfinite(g).all()
    assert (g > e + 1).sum() > 100


def test_int_hood_one_is_the_ball_measure_in_the_manifold():
    r = 10.0
    p2 = np.array([[50.0, 50.0], [0.0, 0.0], [50.0, 0.0], [50.0, 5.0]])
    seg = r * r * math.acos(0.5) - 5 * math.sqrt(75)
    assert exact.int_hood_one(p2, r, BOX) == pytest.approx(
        [math.pi * r * r, math.pi * r * r / 4, math.pi * r * r / 2, math.pi * r * r - seg])
    assert exact.int_hood_one(np.array([[0.0, 0.0]]), 1.0, Disk([0, 0], 1)) == pytest.approx([math.pi])
    assert exact.int_hood_one(np.array([[0.0], [5.0]]), 2.0, Interval(0, 10)).tolist() == [2.0, 4.0]
    ball = 4 / 3 * math.pi * r ** 3
    cube = Box([0, 0, 0], [100, 100, 100])
    got = exact.int_hood_one(np.array([[50.0, 50, 50], [0, 0, 0], [50, 50, 0], [50, 50, 5]]), r, cube)
    cap = math.pi * 5 ** 2 * (3 * r - 5) / 3
    assert got == pytest.approx([ball, ball / 8, ball / 2, ball - cap], rel=1e-5)


def test_gradient_of_an_analytic_field():
    pts = np.array([[1.0, 2.0], [3.0, -1.0]])
    assert exact.gradient("x**2 + 3*y", pts).tolist() == [[2.0, 3.0], [6.0, 3.0]]
    import sympy
    x, y = sympy.symbols("x y")
    g = exact.gradient(sympy.sqrt(x ** 2 + y ** 2), pts)
    assert g == pytest.approx(pts / np.linalg.norm(pts, axis=1, keepdims=True))
    assert exact.field("x*y", pts).tolist() == [2.0, -3.0]


def test_unsupported_3d_geodesic_is_a_clear_error():
    m = with_obstacles(Box([0, 0, 0], [1, 1, 1]), [Ball([0.5, 0.5, 0.5], 0.2)])
    with pytest.raises(ScenarioError) as err:
        exact.distance_to_region(np.array([[0.1, 0.1, 0.1]]), np.array([[0.9, 0.9, 0.9]]), m)
    assert err.value.key == "manifold"
