"""The reference against closed-form continuum answers (semantics/exact.py).

Meshes: range r = 10 in a 100 x 100 box, the default fine mesh (~200 points
per neighbourhood, jittered lattice) and its refinement (x2 points). The
programs are the library's: ``distance-to`` is the self-healing CRF version
of the seed paper, whose fixed point is the triangle inequality chained
over the mesh; each run is checked to have reached that fixed point.

What limits the accuracy is the mesh spacing h (1.25 m at 200 points per
neighbourhood): a point just outside a source region would be as far from
the region's nearest *mesh* point as the local gap between mesh points
(about 1.1 h, i.e. 1.1% of the diameter here), so the mesh is anchored on
the source's edge (``mesh.region_boundary``), as the compare runner does
for every sensor region; and a path around an obstacle's corner wraps it at
about that distance, so meshes put points on reflex corners. The remaining
O(h) errors shrink with refinement (the second half of each claim).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from proto_ref.language.loader import parse
from proto_ref.semantics import exact
from proto_ref.semantics.mesh import fine_mesh, refine, region_boundary
from proto_ref.semantics.reference import run
from proto_ref.space.manifold import Box, Disk, Union, with_obstacles
from proto_ref.space.sensors import Environment

R = 10.0
BOX = Box([0.0, 0.0], [100.0, 100.0])
DIAMETER = math.hypot(100.0, 100.0)
SOURCE = Disk((50.0, 50.0), 10.0)


def _run(src, medium, region, rounds):
    """The last two rounds' values of ``src`` with (sense 1) = the region."""
    env = Environment().set_region("sense", 1, region)
    tr = run(parse(src), medium, rounds=rounds, environment=env, rng=np.random.default_rng(0))
    return tr.rounds[-2].value, tr.rounds[-1].value


def _leaves(v):
    return [np.asarray(x) for x in v] if isinstance(v, tuple) else [np.asarray(v)]


def _converged(before, after) -> bool:
    return all(np.array_equal(a, b) for a, b in zip(_leaves(before), _leaves(after)))


@pytest.fixture(scope="module")
def box_meshes():
    coarse = fine_mesh(BOX, R, rng=np.random.default_rng(1), anchors=(region_boundary(SOURCE),))
    return coarse, refine(coarse, rng=np.random.default_rng(11))


@pytest.fixture(scope="module")
def coarse_run(box_meshes):
    before, after = _run("(tup (distance-to (sense 1)) (dilate (sense 1) 30) (int-hood 1))",
                         box_meshes[0], SOURCE, rounds=26)
    assert _converged(before, after)
    return after


@pytest.fixture(scope="module")
def refined_distance(box_meshes):
    before, after = _run("(distance-to (sense 1))", box_meshes[1], SOURCE, rounds=26)
    assert _converged(before, after)
    return np.asarray(after)


def _weighted_mean(values, medium):
    w = np.asarray(medium.weights)
    return float((np.abs(values) * w).sum() / w.sum())


def test_distance_to_a_disk_within_one_percent_of_the_diameter(box_meshes, coarse_run,
                                                                 refined_distance):
    coarse, refined = box_meshes
    err_c = np.asarray(coarse_run[0]) - exact.distance_to(BOX, SOURCE, coarse.positions)
    err_r = refined_distance - exact.distance_to(BOX, SOURCE, refined.positions)
    # The default mesh: within 1% of the diameter everywhere; the refined
    # mesh likewise, and closer on average.
    assert np.abs(err_c).max() <= 0.01 * DIAMETER, np.abs(err_c).max()
    assert np.abs(err_r).max() <= 0.01 * DIAMETER, np.abs(err_r).max()
    assert _weighted_mean(err_r, refined) < _weighted_mean(err_c, coarse)
    assert err_c.min() > -1e-9 and err_r.min() > -1e-9   # a mesh path is never shorter


def test_dilate_misclassifies_less_than_two_percent_of_the_area(box_meshes, coarse_run):
    m = box_meshes[0]
    truth = exact.dilate(m.positions, SOURCE, BOX, 30.0)
    wrong = (np.asarray(coarse_run[1]) != 0) != np.asarray(truth, dtype=bool)
    assert wrong.any()          # the boundary is really discretised ...
    w = np.asarray(m.weights)
    assert w[wrong].sum() / w.sum() < 0.02     # ... on a thin band only


def test_int_hood_one_on_the_default_mesh_is_the_ball_area_on_average(box_meshes, coarse_run):
    p = np.asarray(box_meshes[0].positions)
    interior = np.all((p > R) & (p < 100 - R), axis=1)
    rel = np.asarray(coarse_run[2])[interior] / (math.pi * R * R) - 1
    assert abs(rel.mean()) <= 0.005 and np.abs(rel).mean() <= 0.02


def test_int_hood_one_at_interior_points_within_two_percent_of_pi_r2():
    # Pointwise 2% needs the Voronoi cells cut by the ball's rim to average
    # out: about 600 points per neighbourhood. Two rounds: a local summarised
    # is a place with its own presence (§3.2), so round 1 sees itself alone.
    square = Box([0.0, 0.0], [40.0, 40.0])
    m = fine_mesh(square, R, points_per_neighbourhood=600, rng=np.random.default_rng(5))
    area = np.asarray(run(parse("(int-hood 1)"), m, rounds=2).final.value)
    p = np.asarray(m.positions)
    interior = np.all((p > R) & (p < 40 - R), axis=1)
    assert interior.sum() > 200
    assert np.abs(area[interior] / (math.pi * R * R) - 1).max() <= 0.02
    # Near the walls it is the area of the ball inside the square.
    truth = exact.int_hood_one(p, R, square)
    assert np.abs(area / truth - 1).max() <= 0.05


def test_distance_around_an_obstacle_within_two_percent_of_the_geodesic():
    wall = Box([45.0, 0.0], [55.0, 70.0])
    space = with_obstacles(BOX, [wall])
    source = Disk((20.0, 40.0), 8.0)
    m = fine_mesh(space, R, rng=np.random.default_rng(3))
    before, after = _run("(distance-to (sense 1))", m, source, rounds=40)
    assert _converged(before, after)
    d = np.asarray(after)
    geodesic = exact.distance_to(space, source, m.positions)
    behind = geodesic > exact.distance_to(BOX, source, m.positions) + 5.0
    assert behind.sum() > 1000    # the wall bends the geodesics of many points
    err = d - geodesic
    assert np.abs(err).max() <= 0.02 * geodesic.max()
    assert (np.abs(err[behind]) / geodesic[behind]).mean() <= 0.02


def test_distance_is_exactly_inf_on_a_component_without_the_source():
    left, right = Box([0.0, 0.0], [40.0, 40.0]), Box([60.0, 0.0], [100.0, 40.0])
    m = fine_mesh(Union([left, right]), R, points_per_neighbourhood=60,
                  rng=np.random.default_rng(4))
    _, d = _run("(distance-to (sense 1))", m, Disk((10.0, 10.0), 5.0), rounds=20)
    d = np.asarray(d)
    on_right = np.asarray(m.positions)[:, 0] > 50
    assert on_right.sum() > 100
    assert np.all(d[on_right] == np.inf)
    assert np.all(np.isfinite(d[~on_right]))
