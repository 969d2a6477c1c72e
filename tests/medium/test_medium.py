"""Medium: CSR neighbourhoods, weights, line of sight, motion, limits."""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from proto_ref.language.errors import ScenarioError
from proto_ref.runtime import Neighbourhood
from proto_ref.semantics.medium import Medium
from proto_ref.space import Box, Disk, with_obstacles


def _medium(n=300, r=1.5, seed=0, **kw):
    pts = Box([0, 0], [10, 10]).sample(n, np.random.default_rng(seed))
    return Medium.from_points(pts, r, manifold=Box([0, 0], [10, 10]), **kw)


def test_csr_invariants():
    m = _medium()
    assert m.indptr.shape == (m.n + 1,) and m.indptr[0] == 0 and m.indptr[-1] == m.n_edges
    rows = np.repeat(np.arange(m.n), np.diff(m.indptr))
    assert np.array_equal(rows, m.src)
    # sorted by src then dst, one self edge per row
    key = m.src * m.n + m.dst
    assert np.all(np.diff(key) > 0)
    assert np.array_equal(np.flatnonzero(m.src == m.dst).size, m.n)
    # symmetric (unit disk): every (i, j) has its (j, i)
    fwd = set(zip(m.src.tolist(), m.dst.tolist()))
    assert all((j, i) in fwd for i, j in fwd)


def test_edges_are_exactly_the_pairs_within_range():
    m = _medium()
    lists = cKDTree(m.positions).query_ball_point(m.positions, m.radius)
    assert m.n_edges == sum(len(l) for l in lists)
    for i in (0, 17, 123):
        assert m.dst[m.indptr[i]:m.indptr[i + 1]].tolist() == sorted(lists[i])


def test_neighbourhood_record():
    m = Medium.from_points(np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0]]), 1.5, period=0.5,
                           weights=np.array([1.0, 2.0, 3.0]))
    h = m.neighbourhood()
    assert isinstance(h, Neighbourhood)
    assert h.src.tolist() == [0, 0, 1, 1, 2] and h.dst.tolist() == [0, 1, 0, 1, 2]
    assert h.vec.tolist() == [[0, 0], [1, 0], [-1, 0], [0, 0], [0, 0]]
    assert h.lag.tolist() == [0.0, 0.5, 0.5, 0.0, 0.0]
    assert h.weight.tolist() == [1.0, 2.0, 1.0, 2.0, 3.0]
    assert h.is_self.tolist() == [True, False, False, True, True]
    assert m.neighbour_counts().tolist() == [2, 2, 1]


def test_weights_and_density():
    m = _medium(n=200, r=3.0)     # the half-range disks cover the box
    assert m.weights.sum() == pytest.approx(100.0, rel=1e-9)
    iso = Medium.from_points(np.array([[0.0, 0.0], [50.0, 50.0]]), 2.0)
    assert iso.density() == pytest.approx([1.0, 1.0])
    mit = _medium(weights="mit")
    assert mit.weights == pytest.approx(math.pi * mit.radius ** 2 / mit.neighbour_counts())


def test_line_of_sight_cuts_edges_across_an_obstacle():
    space = with_obstacles(Box([0, 0], [10, 10]), [Box([4.9, 0], [5.1, 10])])
    pts = np.array([[4.5, 5.0], [5.5, 5.0], [4.5, 5.5]])
    blind = Medium.from_points(pts, 2.0, manifold=space)
    seen = Medium.from_points(pts, 2.0, manifold=space, line_of_sight=True)
    assert blind.n_edges == 9
    assert seen.n_edges == 5
    assert (0, 1) not in set(zip(seen.src.tolist(), seen.dst.tolist()))


def test_moved_recomputes_neighbourhoods_and_weights():
    m = Medium.from_points(np.array([[0.0, 0.0], [5.0, 0.0]]), 2.0)
    assert m.n_edges == 2
    moved = m.moved(np.array([[0.0, 0.0], [1.0, 0.0]]))
    assert moved.n_edges == 4 and moved.radius == 2.0 and moved.period == m.period
    assert moved.weights.sum() < m.weights.sum()
    assert moved.neighbourhood().vec[1].tolist() == [1.0, 0.0]


def test_bad_inputs_name_their_parameter():
    for r in (0, -1, float("nan")):
        with pytest.raises(ScenarioError) as err:
            Medium.from_points(np.zeros((3, 2)), r)
        assert err.value.key == "radius"
    with pytest.raises(ScenarioError) as err:
        Medium.from_points(np.zeros((3, 2)), 1.0, weights="heavy")
    assert err.value.key == "weights"
    with pytest.raises(ScenarioError) as err:
        Medium.from_points(np.zeros((3, 2)), 1.0, line_of_sight=True)
    assert err.value.key == "line_of_sight"


def test_memory_estimate_refuses_before_allocating():
    pts = np.random.default_rng(0).random((5000, 2))
    with pytest.raises(ScenarioError) as err:
        Medium.from_points(pts, 0.5, memory_limit=10 * 2 ** 20)
    assert err.value.key == "radius" and "GiB" in err.value.message


def test_line_of_sight_round_a_polygon_hole_and_on_a_large_medium():
    from proto_ref.space import Polygon
    ring = Polygon([[0, 0], [20, 0], [20, 20], [0, 20]], [[[8, 8], [12, 8], [12, 12], [8, 12]]])
    pts = ring.sample(3000, np.random.default_rng(1))
    m = Medium.from_points(pts, 5.0, manifold=ring, line_of_sight=True)
    a, b = m.positions[m.src], m.positions[m.dst]
    assert ring.line_of_sight(a, b).all()
    # brute force: the edges dropped are exactly the pairs the hole hides
    full = Medium.from_points(pts, 5.0, manifold=ring)
    hidden = ~ring.line_of_sight(full.positions[full.src], full.positions[full.dst])
    assert full.n_edges - m.n_edges == hidden.sum() > 0
