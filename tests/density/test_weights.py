"""Voronoi weights: they tile the covered space; density is 1 when isolated."""

import math
import time

import numpy as np
import pytest
import shapely

from proto_ref.density import (count_for_neighbours, density, expected_neighbours, mit_weights,
                               radius_for_neighbours, voronoi_weights)
from proto_ref.language.errors import ScenarioError
from proto_ref.space import Ball, Box, Disk, Interval, Polygon, Union, with_obstacles
from proto_ref.space.geometry import ball_lens_volume, lens_area


def _covered_area(points, r, manifold=None):
    disks = shapely.union_all(shapely.buffer(shapely.points(points), r / 2, quad_segs=512))
    return (disks if manifold is None else disks.intersection(manifold.shape())).area


def _covered_length(x, r, spans):
    lo, hi = np.sort(x - r / 2), np.sort(x + r / 2)
    grid = np.linspace(min(s[0] for s in spans), max(s[1] for s in spans), 200001)
    covered = np.zeros_like(grid, dtype=bool)
    for a, b in zip(lo, hi):
        covered |= (grid >= a) & (grid <= b)
    inside = np.zeros_like(covered)
    for a, b in spans:
        inside |= (grid >= a) & (grid <= b)
    return (covered & inside).mean() * (grid[-1] - grid[0])


def test_1d_weights_are_exact_and_sum_to_the_covered_length():
    x = np.array([0.0, 1.0, 1.0, 10.0])
    assert voronoi_weights(x[:, None], 4.0, Interval(0, 20)).tolist() == [0.5, 1.25, 1.25, 4.0]
    rng = np.random.default_rng(0)
    m = with_obstacles(Interval(0, 50), [Interval(20, 22)])
    pts = m.sample(40, rng)
    w = voronoi_weights(pts, 3.0, m)
    assert w.sum() == pytest.approx(_covered_length(pts[:, 0], 3.0, [(0, 20), (22, 50)]), abs=1e-3)


def test_2d_two_points_match_the_lens_formula():
    r, d = 2.0, 0.7
    w = voronoi_weights(np.array([[0.0, 0.0], [d, 0.0]]), r)
    exact = (2 * math.pi - lens_area(np.array([d]), 1.0, 1.0)[0]) / 2
    assert w == pytest.approx([exact, exact], rel=1e-12)


@pytest.mark.parametrize("manifold", [
    None,
    Box([0, 0], [30, 30]),
    Polygon([[0, 0], [30, 0], [30, 30], [0, 30]], [[[10, 10], [20, 10], [20, 20], [10, 20]]]),
    with_obstacles(Box([0, 0], [30, 30]), [Box([12, -1], [14, 25])]),
    Disk([15, 15], 15),
    Union([Box([0, 0], [12, 30]), Box([18, 0], [30, 30])]),
], ids=["none", "box", "hole", "obstacle", "disk", "union"])
def test_2d_weights_sum_to_the_covered_area(manifold):
    rng = np.random.default_rng(1)
    pts = (Box([0, 0], [30, 30]) if manifold is None else manifold).sample(150, rng)
    r = 4.0
    w = voronoi_weights(pts, r, manifold)
    assert np.all(w > 0)
    assert w.sum() == pytest.approx(_covered_area(pts, r, manifold), rel=2e-4)


def test_2d_fully_covered_box_sums_to_its_area_for_10k_points_quickly():
    box = Box([0, 0], [100, 100])
    pts = box.sample(10_000, np.random.default_rng(2))
    t = time.perf_counter()
    w = voronoi_weights(pts, 10.0, box)
    assert time.perf_counter() - t < 10.0
    assert w.sum() == pytest.approx(1e4, rel=1e-9)


def test_3d_two_points_match_the_ball_lens_volume():
    r = 4.0
    for d in (0.3, 1.0, 2.5):
        w = voronoi_weights(np.array([[0.0, 0.0, 0.0], [d, 0.0, 0.0]]), r)
        exact = (2 * 4 / 3 * math.pi * 8 - ball_lens_volume(np.array([d]), 2.0, 2.0)[0]) / 2
        assert w == pytest.approx([exact, exact], rel=2e-3)


def test_3d_weights_sum_to_the_covered_volume():
    box = Box([0, 0, 0], [10, 10, 10])
    pts = box.sample(1500, np.random.default_rng(3))
    assert voronoi_weights(pts, 4.0, box).sum() == pytest.approx(1000.0, rel=1e-4)
    ball = Ball([0, 0, 0], 5)
    pts = ball.sample(800, np.random.default_rng(4))
    assert voronoi_weights(pts, 4.0, ball).sum() == pytest.approx(ball.measure(), rel=1e-4)


def test_3d_non_convex_manifold_uses_the_lattice_within_a_percent():
    u = Union([Box([0, 0, 0], [6, 6, 6]), Box([6, 0, 0], [12, 3, 3])])
    pts = u.sample(600, np.random.default_rng(5))
    assert voronoi_weights(pts, 3.0, u).sum() == pytest.approx(u.measure(), rel=1e-2)


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_an_isolated_point_has_density_one(dim):
    r = 3.0
    pts = np.zeros((1, dim))
    w = voronoi_weights(pts, r)
    assert density(w, r, dim) == pytest.approx([1.0], rel=2e-3)
    far = np.vstack([pts, np.full((1, dim), 100.0)])
    assert density(voronoi_weights(far, r), r, dim) == pytest.approx([1.0, 1.0], rel=2e-3)


def test_coincident_points_share_their_weight():
    w = voronoi_weights(np.array([[0.0, 0.0], [0.0, 0.0], [5.0, 5.0]]), 2.0)
    assert w == pytest.approx([math.pi / 2, math.pi / 2, math.pi])


def test_density_formulas_per_dimension():
    assert density([1.0], 2.0, 1) == pytest.approx([2.0])
    assert density([1.0], 2.0, 2) == pytest.approx([math.pi])
    assert density([1.0], 2.0, 3) == pytest.approx([math.pi * 8 / 6])
    assert density([0.0], 2.0, 2)[0] == np.inf


def test_mit_volume_element():
    assert mit_weights([1, 4], 2.0, 2) == pytest.approx([4 * math.pi, math.pi])
    with pytest.raises(ScenarioError):
        mit_weights([0], 1.0, 2)


def test_expected_neighbours_and_its_inverses():
    m = Box([0, 0], [100, 100])
    k = expected_neighbours(1000, 10.0, m)
    assert k == pytest.approx(1000 * math.pi * 100 / 1e4)
    assert radius_for_neighbours(k, 1000, m) == pytest.approx(10.0)
    assert count_for_neighbours(k, 10.0, m) == 1000


def test_bad_radius_is_named():
    with pytest.raises(ScenarioError) as err:
        voronoi_weights(np.zeros((2, 2)), 0.0)
    assert err.value.key == "radius"


def test_3d_interior_cells_are_exact_polyhedra():
    from scipy.spatial import ConvexHull

    from proto_ref.density.cells3d import Triangulation3D
    pts = np.random.default_rng(6).random((400, 3)) * 10
    tri = Triangulation3D(pts, 6.0)
    inner = tri.inner_cells(6.0)
    vol = tri.cell_volumes(inner)
    assert inner.sum() > 100
    for k in np.flatnonzero(inner)[:20]:
        around = np.flatnonzero((tri.simplices == k).any(axis=1))
        assert vol[k] == pytest.approx(ConvexHull(tri.centres[around]).volume, rel=1e-9)
    assert voronoi_weights(pts, 6.0)[inner] == pytest.approx(vol[inner], rel=1e-12)


def test_3d_sparse_points_with_no_interior_cell():
    pts = np.random.default_rng(3).uniform(0, 3, (40, 3))
    w = voronoi_weights(pts, 1.0)
    assert np.all(w > 0) and np.all(w <= math.pi / 6 + 1e-9)
