"""Fine meshes: neighbourhood size on target, refinement doubles, limits."""

import numpy as np
import pytest

from proto_ref.language.errors import ScenarioError
from proto_ref.semantics.mesh import MeshSpec, fine_mesh, refine
from proto_ref.space import Ball, Box, Interval, with_obstacles

BOX = Box([0, 0], [60, 60])


def _interior_counts(m, r, lo, hi):
    p = m.positions
    inner = np.all((p > lo + r) & (p < hi - r), axis=1)
    return m.neighbour_counts()[inner]


@pytest.mark.parametrize("method", ["jittered", "halton", "sobol"])
def test_neighbourhood_size_is_about_the_target(method):
    m = fine_mesh(BOX, 6.0, points_per_neighbourhood=80, rng=np.random.default_rng(0),
                  method=method)
    counts = _interior_counts(m, 6.0, 0.0, 60.0)
    assert counts.mean() == pytest.approx(80, rel=0.05)
    assert BOX.contains(m.positions).all()
    assert m.weights.sum() == pytest.approx(BOX.measure(), rel=1e-9)


def test_mesh_in_1d_and_3d():
    m1 = fine_mesh(Interval(0, 100), 5.0, points_per_neighbourhood=50)
    assert _interior_counts(m1, 5.0, 0.0, 100.0).mean() == pytest.approx(50, rel=0.05)
    cube = Box([0, 0, 0], [10, 10, 10])
    m3 = fine_mesh(cube, 2.5, points_per_neighbourhood=100, rng=np.random.default_rng(1))
    # A lattice of ~13 cells a side rounds the count by a few per cent.
    assert _interior_counts(m3, 2.5, 0.0, 10.0).mean() == pytest.approx(100, rel=0.08)
    # The half-range balls leave small pockets uncovered; compare with coverage.
    from scipy.spatial import cKDTree
    probe = np.random.default_rng(9).random((400_000, 3)) * 10
    covered = (cKDTree(m3.positions).query(probe)[0] <= 1.25).mean() * 1000.0
    assert m3.weights.sum() == pytest.approx(covered, rel=2e-3)


def test_same_seed_same_mesh():
    a = fine_mesh(BOX, 6.0, points_per_neighbourhood=30, rng=np.random.default_rng(5))
    b = fine_mesh(BOX, 6.0, points_per_neighbourhood=30, rng=np.random.default_rng(5))
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.weights, b.weights)


def test_refine_doubles_the_points():
    m = fine_mesh(BOX, 6.0, points_per_neighbourhood=30, rng=np.random.default_rng(0))
    finer = refine(m, np.random.default_rng(1))
    assert finer.n / m.n == pytest.approx(2.0, rel=0.03)
    assert finer.radius == m.radius
    assert finer.mesh_spec.points_per_neighbourhood == 60
    assert refine(m.mesh_spec).n == finer.n or abs(refine(m.mesh_spec).n - finer.n) < 0.03 * finer.n


def test_non_convex_mesh_cuts_edges_through_obstacles_by_default():
    space = with_obstacles(BOX, [Box([29, 0], [31, 50])])
    m = fine_mesh(space, 6.0, points_per_neighbourhood=30, rng=np.random.default_rng(0))
    x = m.positions[:, 0]
    y = m.positions[:, 1]
    across = (x[m.src] < 29) & (x[m.dst] > 31) & (y[m.src] < 45) & (y[m.dst] < 45)
    assert not across.any()
    assert space.contains(m.positions).all()


def test_too_large_mesh_is_refused_naming_points_per_neighbourhood():
    with pytest.raises(ScenarioError) as err:
        fine_mesh(Box([0, 0], [1e4, 1e4]), 1.0, points_per_neighbourhood=500)
    assert err.value.key == "points_per_neighbourhood"
    with pytest.raises(ScenarioError) as err:
        fine_mesh(BOX, 6.0, points_per_neighbourhood=0)
    assert err.value.key == "points_per_neighbourhood"
    with pytest.raises(ScenarioError) as err:
        fine_mesh(BOX, -1.0)
    assert err.value.key == "radius"
    with pytest.raises(ScenarioError) as err:
        fine_mesh(BOX, 6.0, method="voxel")
    assert err.value.key == "method"


def test_mesh_spec_count():
    spec = MeshSpec(Ball([0, 0, 0], 10.0), 2.0, 100)
    assert spec.count == round(100 * (10.0 / 2.0) ** 3)


def test_mesh_points_sit_on_obstacle_corners_and_see_round_them():
    space = with_obstacles(BOX, [Box([29, 0], [31, 50])])
    m = fine_mesh(space, 6.0, points_per_neighbourhood=30, rng=np.random.default_rng(0))
    corners = np.array([[29.0, 50.0], [31.0, 50.0]])
    idx = [int(np.flatnonzero(np.all(m.positions == c, axis=1))[0]) for c in corners]
    row = m.dst[m.indptr[idx[0]]:m.indptr[idx[0] + 1]]
    assert idx[1] in row          # along the obstacle's top face: touching is not blocking


def test_anchored_mesh_holds_points_on_a_region_edge_and_refine_keeps_them():
    """A sensor region's edge lies on mesh points, at both resolutions."""
    import numpy as np

    from proto_ref.semantics.mesh import fine_mesh, refine, region_boundary
    from proto_ref.space.manifold import Box, Disk

    box, disk = Box([0, 0], [50, 50]), Disk((20.0, 20.0), 6.0)
    m = fine_mesh(box, 8.0, points_per_neighbourhood=80, rng=np.random.default_rng(0),
                  anchors=(region_boundary(disk),))
    r = np.linalg.norm(m.positions - np.array([20.0, 20.0]), axis=1)
    on_edge = np.abs(r - 6.0) < 1e-3   # on the 256-gon outline
    assert on_edge.sum() >= 2 * np.pi * 6.0 / 2.0      # about one per spacing (~1.8)
    assert disk.contains(m.positions[on_edge]).all()     # the sensor reads true there
    finer = refine(m, rng=np.random.default_rng(1))
    r2 = np.linalg.norm(finer.positions - np.array([20.0, 20.0]), axis=1)
    assert (np.abs(r2 - 6.0) < 1e-3).sum() > on_edge.sum()
