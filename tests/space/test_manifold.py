"""Manifolds: membership, measure, sampling, line of sight, specs."""

import math

import numpy as np
import pytest

from proto_ref.language.errors import ScenarioError
from proto_ref.space import Ball, Box, Disk, Interval, Manifold, Polygon, Union, with_obstacles

SQUARE = [[0, 0], [10, 0], [10, 10], [0, 10]]
HOLE = [[4, 4], [6, 4], [6, 6], [4, 6]]


def test_measures_of_the_basic_shapes():
    assert Interval(-1, 3).measure() == 4
    assert Box([0, 0], [3, 4]).measure() == 12
    assert Box([0, 0, 0], [1, 2, 3]).measure() == 6
    assert Disk([1, 1], 2).measure() == pytest.approx(4 * math.pi)
    assert Ball([0, 0, 0], 1).measure() == pytest.approx(4 / 3 * math.pi)
    assert Polygon(SQUARE, [HOLE]).measure() == 96


def test_membership_is_closed_and_excludes_holes():
    p = Polygon(SQUARE, [HOLE])
    inside = p.contains(np.array([[0, 0], [5, 5], [4, 5], [1, 1], [11, 1]]))
    assert inside.tolist() == [True, False, True, True, False]
    assert Disk([0, 0], 1).contains(np.array([[1, 0], [1, 0.01]])).tolist() == [True, False]


def test_sample_is_inside_and_bit_identical_for_a_seed():
    m = with_obstacles(Box([0, 0], [10, 10]), [Polygon(HOLE)])
    a = m.sample(500, np.random.default_rng(7))
    b = m.sample(500, np.random.default_rng(7))
    assert a.shape == (500, 2) and m.contains(a).all()
    assert np.array_equal(a, b)


def test_line_of_sight_blocked_by_an_obstacle_and_a_hole():
    wall = Box([4, -1], [6, 8])
    m = with_obstacles(Box([0, 0], [10, 10]), [wall])
    a = np.array([[1.0, 1.0], [1.0, 9.0], [1.0, 1.0]])
    b = np.array([[9.0, 1.0], [9.0, 9.0], [2.0, 7.0]])
    assert m.line_of_sight(a, b).tolist() == [False, True, True]
    p = Polygon(SQUARE, [HOLE])
    assert p.line_of_sight(np.array([[1, 5], [1, 1]]), np.array([[9, 5], [9, 1]])).tolist() == \
        [False, True]


def test_line_of_sight_leaves_a_non_convex_manifold():
    ell = Polygon([[0, 0], [10, 0], [10, 2], [2, 2], [2, 10], [0, 10]])
    assert not ell.convex
    seen = ell.line_of_sight(np.array([[9.0, 1.0], [1.0, 1.0]]), np.array([[1.0, 9.0], [1.0, 9.0]]))
    assert seen.tolist() == [False, True]


def test_union_may_be_disconnected_and_blocks_between_parts():
    u = Union([Disk([0, 0], 1), Disk([5, 0], 1)])
    assert u.components() == 2
    assert u.measure() == pytest.approx(2 * math.pi)
    assert u.component_labels(np.array([[0, 0], [5, 0], [2.5, 0]])).tolist() == [0, 1, -1]
    assert u.line_of_sight(np.array([[0.0, 0.0]]), np.array([[5.0, 0.0]])).tolist() == [False]
    touching = Union([Box([0, 0, 0], [1, 1, 1]), Box([1, 0, 0], [2, 1, 1])])
    assert touching.components() == 1
    assert touching.line_of_sight(np.array([[0.5, 0.5, 0.5]]), np.array([[1.5, 0.5, 0.5]]))[0]


def test_overlapping_union_measure():
    u = Union([Box([0, 0], [2, 2]), Box([1, 1], [3, 3])])
    assert u.measure() == pytest.approx(7.0)
    assert Union([Interval(0, 2), Interval(1, 4)]).measure() == pytest.approx(4.0)


def test_from_spec_builds_every_kind():
    specs = [
        ({"kind": "interval", "a": 0, "b": 2}, 2.0),
        ({"kind": "box", "lo": [0, 0], "hi": [100, 100]}, 1e4),
        ({"kind": "box", "lo": [0, 0, 0], "hi": [1, 1, 1]}, 1.0),
        ({"kind": "disk", "center": [0, 0], "r": 1}, math.pi),
        ({"kind": "ball", "center": [0, 0, 0], "radius": 1}, 4 / 3 * math.pi),
        ({"kind": "polygon", "shell": SQUARE, "holes": [HOLE]}, 96.0),
        ({"kind": "union", "parts": [{"kind": "box", "lo": [0, 0], "hi": [1, 1]},
                                     {"kind": "box", "lo": [5, 0], "hi": [6, 1]}]}, 2.0),
        ({"kind": "box", "lo": [0, 0], "hi": [10, 10],
          "obstacles": [{"kind": "box", "lo": [4, 4], "hi": [6, 6]}]}, 96.0),
    ]
    for spec, measure in specs:
        m = Manifold.from_spec(spec)
        assert m.measure() == pytest.approx(measure, rel=1e-9), spec
        assert Manifold.from_spec(m.to_spec()).measure() == pytest.approx(measure, rel=1e-9)


@pytest.mark.parametrize("spec,key", [
    ({"kind": "blob"}, "manifold.kind"),
    ({"kind": "box", "lo": [0, 0]}, "manifold.hi"),
    ({"kind": "box", "lo": [0, 0], "hi": [1, -1]}, "manifold.hi"),
    ({"kind": "box", "lo": [0, 0], "hi": [1, "a"]}, "manifold.hi"),
    ({"kind": "disk", "center": [0, 0], "r": -1}, "manifold.r"),
    ({"kind": "disk", "center": [0], "r": 1}, "manifold.center"),
    ({"kind": "polygon", "shell": [[0, 0], [1, 1]]}, "manifold.shell"),
    ({"kind": "polygon", "shell": [[0, 0], [1, 1], [1, 0], [0, 1]]}, "manifold.shell"),
    ({"kind": "union", "parts": []}, "manifold.parts"),
    ({"kind": "union", "parts": [{"kind": "box", "lo": [0, 0], "hi": [1, 1]},
                                 {"kind": "disk", "center": [0, 0], "r": 0}]}, "manifold.parts[1].r"),
    ({"kind": "box", "lo": [0, 0], "hi": [1, 1], "obstacles": [{"kind": "ball", "center": [0, 0, 0], "r": 1}]},
     "manifold.obstacles[0]"),
    ("box", "manifold"),
])
def test_bad_specs_name_their_key(spec, key):
    with pytest.raises(ScenarioError) as err:
        Manifold.from_spec(spec)
    assert err.value.key == key, err.value


def test_sampling_a_negative_count_is_an_error():
    with pytest.raises(ScenarioError) as err:
        Box([0, 0], [1, 1]).sample(-1, np.random.default_rng(0))
    assert err.value.key == "n"


def test_3d_obstacles_block_line_of_sight_but_touching_does_not():
    cube = Box([0, 0, 0], [10, 10, 10])
    m = with_obstacles(cube, [Union([Box([4, 0, 0], [6, 10, 5]), Ball([5, 5, 8], 1)])])
    a = np.array([[1.0, 5, 2], [1.0, 5, 5], [1.0, 5, 8], [1.0, 5, 9.5]])
    b = np.array([[9.0, 5, 2], [9.0, 5, 5], [9.0, 5, 8], [9.0, 5, 9.5]])
    assert m.line_of_sight(a, b).tolist() == [False, True, False, True]
    assert m.measure() == pytest.approx(1000 - 100 - 4 / 3 * math.pi, rel=5e-3)
