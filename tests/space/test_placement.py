"""Placements: inside the manifold, the right count, deterministic for a seed."""

import numpy as np
import pytest

from proto_ref.language.errors import ScenarioError
from proto_ref.space import (Ball, Box, Disk, Interval, default_arena, fixed, from_file, grid,
                             hex_grid, place, with_obstacles)

ARENAS = [default_arena(), Disk([0, 0], 10), Interval(0, 5), Ball([0, 0, 0], 3),
          with_obstacles(Box([0, 0], [10, 10]), [Box([3, 3], [7, 7])])]


@pytest.mark.parametrize("kind", ["uniform", "grid", "jittered", "hex"])
@pytest.mark.parametrize("m", ARENAS, ids=lambda m: type(m).__name__)
def test_placements_are_inside_and_bit_identical_for_a_seed(kind, m):
    a = place(kind, m, 57, np.random.default_rng(3))
    b = place(kind, m, 57, np.random.default_rng(3))
    assert a.shape == (57, m.dim) and a.dtype == np.float64
    assert m.contains(a).all()
    assert np.array_equal(a, b)
    assert np.unique(a, axis=0).shape[0] == 57


def test_uniform_differs_between_seeds_and_default_arena_is_132_by_100():
    arena = default_arena()
    lo, hi = arena.bounds()
    assert (hi - lo).tolist() == [132.0, 100.0]
    a = place("uniform", arena, 10, np.random.default_rng(1))
    b = place("uniform", arena, 10, np.random.default_rng(2))
    assert not np.array_equal(a, b)


def test_grid_of_a_square_is_the_regular_lattice():
    p = grid(Box([0, 0], [10, 10]), 25)
    assert sorted(set(p[:, 0].tolist())) == [1.0, 3.0, 5.0, 7.0, 9.0]
    assert sorted(set(p[:, 1].tolist())) == [1.0, 3.0, 5.0, 7.0, 9.0]


def test_hex_grid_neighbours_are_equidistant():
    p = hex_grid(Box([0, 0], [20, 20]), 60)
    from scipy.spatial import cKDTree
    d, _ = cKDTree(p).query(p, k=2)
    assert np.allclose(d[:, 1], d[0, 1])


def test_fixed_checks_shape_and_membership():
    m = Box([0, 0], [1, 1])
    assert fixed([[0.5, 0.5]], m).shape == (1, 2)
    for bad in ([[2.0, 0.5]], [[np.nan, 0.1]], [1, 2, 3, 4]):
        with pytest.raises(ScenarioError) as err:
            fixed(bad, m)
        assert err.value.key == "positions"


def test_from_file_with_and_without_header(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("x,y\n1,2\n3,4\n")
    assert from_file(f).tolist() == [[1, 2], [3, 4]]
    g = tmp_path / "q.csv"
    g.write_text("1,2,3\n4,5,6\n")
    assert from_file(g).shape == (2, 3)


def test_from_file_errors_name_the_file_and_line(tmp_path):
    f = tmp_path / "bad.csv"
    f.write_text("x,y\n1,2\n3,oops\n")
    with pytest.raises(ScenarioError) as err:
        from_file(f)
    assert err.value.span.file == str(f) and err.value.span.line == 3
    g = tmp_path / "out.csv"
    g.write_text("1,2\n50,50\n")
    with pytest.raises(ScenarioError) as err:
        from_file(g, Box([0, 0], [10, 10]))
    assert err.value.span.line == 2
    with pytest.raises(ScenarioError) as err:
        from_file(tmp_path / "missing.csv")
    assert "missing.csv" in err.value.location


def test_bad_requests_name_the_parameter():
    m = Box([0, 0], [1, 1])
    with pytest.raises(ScenarioError) as err:
        place("uniform", m, -3, np.random.default_rng(0))
    assert err.value.key == "n"
    with pytest.raises(ScenarioError) as err:
        place("spiral", m, 3, np.random.default_rng(0))
    assert err.value.key == "placement.kind"
    with pytest.raises(ScenarioError) as err:
        place("jittered", m, 3, np.random.default_rng(0), jitter=2)
    assert err.value.key == "jitter"
    with pytest.raises(ScenarioError) as err:
        place("fixed", m, 2, np.random.default_rng(0), points=[[0.5, 0.5]])
    assert err.value.key == "n"


def test_unknown_placement_options_are_named():
    with pytest.raises(ScenarioError) as err:
        place("jittered", Box([0, 0], [1, 1]), 3, np.random.default_rng(0), spacing=2)
    assert err.value.key == "placement.spacing"
