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
