"""Point-robot physics: speed cap, walls, the bump skirt, actuation error, 3D floor."""

import numpy as np
from scipy.spatial.distance import pdist

from proto_ref.platforms.platform import Body
from proto_ref.space.manifold import Box
from proto_ref.space.physics import Physics, velocity_columns


def test_velocity_columns_pad_and_truncate():
    v = velocity_columns((np.array([1.0, 2.0]),), 3, 2)
    assert v.tolist() == [[1, 0, 0], [2, 0, 0]]
    v = velocity_columns(tuple(np.ones(2) for _ in range(4)), 2, 2)
    assert v.shape == (2, 2)


def test_speed_cap_and_actuation_error():
    ph = Physics(Body(max_speed=0.08), None)
    v = ph.velocity(np.array([[1.0, 0.0], [0.03, 0.04]]))
    assert np.allclose(np.linalg.norm(v, axis=1), [0.08, 0.05])
    noisy = Physics(Body(actuation_error=0.1), None, np.random.default_rng(0))
    v = noisy.velocity(np.ones((5000, 2)))
    assert abs(v.std() - 0.1) < 0.01 and abs(v.mean() - 1) < 0.01


def test_hard_walls_stop_bodies_inside():
    box = Box([0, 0], [1, 1])
    ph = Physics(Body(walls="hard"), box)
    pos = ph.step(np.array([[0.5, 0.5], [0.9, 0.5]]), np.array([[0.0, 0.0], [1.0, 0.0]]), 1.0)
    assert np.all(box.contains(pos)) and pos[1, 0] > 0.99 and pos[0, 0] == 0.5


def test_sliding_walls_keep_the_step_along_the_wall():
    box = Box([0, 0], [1, 1])
    start = np.array([[0.9, 0.5], [0.5, 0.5], [0.95, 0.95]])
    v = np.array([[1.0, 0.2], [0.1, 0.1], [1.0, 1.0]])   # into the wall, inside, a corner
    slide = Physics(Body(walls="slide"), box).step(start, v, 1.0)
    hard = Physics(Body(walls="hard"), box).step(start, v, 1.0)
    assert np.all(box.contains(slide))
    # hard: the diagonal step stops where it meets the wall (y barely moves);
    # slide: x stops at the wall and y takes its whole step, as clipping would
    assert hard[0, 1] < 0.53 and np.allclose(slide[0], [1.0, 0.7], atol=1e-3)
    assert np.array_equal(slide[1], hard[1]) and np.allclose(slide[1], [0.6, 0.6])
    assert np.allclose(slide[2], [1.0, 1.0], atol=1e-3)
    # a body held against the wall keeps sliding, round after round
    pos = np.array([[1.0, 0.1]])
    ph = Physics(Body(walls="slide"), box)
    for _ in range(5):
        pos = ph.step(pos, np.array([[1.0, 0.1]]), 1.0)
    assert np.allclose(pos, [[1.0, 0.6]], atol=1e-3)


def test_bump_skirt_keeps_bodies_apart_and_they_slide():
    rng = np.random.default_rng(1)
    ph = Physics(Body(radius=0.05, bump=True), Box([0, 0], [2, 2]), rng)
    pos = rng.uniform(0.5, 1.5, (80, 2))
    pos = ph.separate(pos)
    for _ in range(30):   # everyone drives at the centre
        v = ph.velocity(np.array([1.0, 1.0]) - pos)
        pos = ph.step(pos, v, 0.5)
    assert pdist(pos).min() > 2 * 0.05 * 0.8
    # a body pushed straight at a resting one slides around it instead of through
    ph2 = Physics(Body(radius=0.1, bump=True), None)
    p = np.array([[0.0, 0.0], [0.5, 0.001]])
    for _ in range(20):
        p = ph2.step(p, np.array([[0.0, 0.0], [-0.1, 0.0]]), 0.5)
    assert np.linalg.norm(p[1] - p[0]) >= 0.2 * 0.95 and p[1, 0] < 0.25


def test_three_dimensions_with_floor():
    ph = Physics(Body(floor=True), None)
    pos = ph.step(np.array([[0.0, 0.0, 0.5]]), np.array([[1.0, 0.0, -2.0]]), 1.0)
    assert pos.tolist() == [[1.0, 0.0, 0.0]]


def test_repelling_walls_push_bodies_off():
    box = Box([0, 0], [1, 1])
    ph = Physics(Body(radius=0.1, walls="repel"), box)
    pos = ph.step(np.array([[0.5, 0.5]]), np.array([[1.0, 0.0]]), 1.0)
    assert box.contains(pos).all() and 0.9 < pos[0, 0] <= 0.96
    hard = Physics(Body(radius=0.1, walls="hard"), box).step(np.array([[0.5, 0.5]]),
                                                               np.array([[1.0, 0.0]]), 1.0)
    assert hard[0, 0] > 0.99
