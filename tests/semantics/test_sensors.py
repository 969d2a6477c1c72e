"""The sensor environment both paths read."""

import math

import numpy as np

from proto_ref.space.manifold import Disk
from proto_ref.space.sensors import Environment, half_range_ball

from .helpers import final


class _Info:
    def __init__(self, radius, weights):
        self.radius, self.weights, self.dim = radius, np.asarray(weights, float), 2


P = np.array([[0.0, 0.0], [3.0, 4.0]])


def _read(env, name, args=()):
    return env.values(name, args, P, 0.0, np.array([5, 6]), _Info(10.0, [1.0, 2.0]))


def test_defaults():
    env = Environment()
    cx, cy = _read(env, "coord")
    assert cx.tolist() == [0.0, 3.0] and cy.tolist() == [0.0, 4.0]
    assert _read(env, "mid").tolist() == [5.0, 6.0]
    assert _read(env, "hood-radius").tolist() == [10.0, 10.0]
    assert _read(env, "area").tolist() == [1.0, 2.0]
    for name in ("is-light", "speed", "bearing", "button", "radius", "wall-bump"):
        assert _read(env, name).tolist() == [0.0, 0.0]
    assert _read(env, "sense", (np.array([2.0, 2.0]),)).tolist() == [0.0, 0.0]


def test_density_of_an_isolated_point_is_one():
    w = half_range_ball(10.0, 2)
    assert math.isclose(w, math.pi * 25)
    env = Environment()
    got = env.values("density", (), P[:1], 0.0, np.array([0]), _Info(10.0, [w]))
    assert np.allclose(got, 1.0)


def test_region_valued_sensor():
    env = Environment().set_region("sense", 1, Disk((0.0, 0.0), 1.0))
    assert _read(env, "sense", (np.array([1.0, 1.0]),)).tolist() == [1.0, 0.0]
    assert _read(env, "is-orange").tolist() == [1.0, 0.0]
    assert _read(env, "sense", (np.array([2.0, 2.0]),)).tolist() == [0.0, 0.0]


def test_sense_index_may_differ_per_point():
    env = Environment().set("sense", 7.0, index=2)
    assert _read(env, "sense", (np.array([1.0, 2.0]),)).tolist() == [0.0, 7.0]


def test_time_dependent_source():
    env = Environment().set("is-light", lambda p, t: p[:, 0] + t)
    got = env.values("is-light", (), P, 2.0, np.array([0, 1]), _Info(1.0, [1, 1]))
    assert got.tolist() == [2.0, 5.0]


def test_programs_read_the_environment():
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] > 0.5, value=3.0)
    assert final("(* 2 (sense 1))", environment=env) == [0.0, 6.0, 6.0]


def _eager_region_read(env, name, index, positions):
    """``Environment._read``'s layers as they were read before the one-number
    path: every source's value as a column (``np.full``), then ``np.where``."""
    from proto_ref.space.sensors import _as_rows, _overwrite, _region_mask

    value = Environment._default(name, positions, None, None)
    for layer in env.layers[(name, index)]:
        v = _as_rows(layer.value, positions.shape[0])
        value = v if layer.region is None else _overwrite(
            value, _region_mask(layer.region, positions, 0.0), v)
    return value


def test_a_number_in_a_region_is_its_column_bit_for_bit():
    """A number set inside a region is ``np.where`` of the number itself (no
    column made of it): the bits of the column's, nans and signed zeros too."""
    pts = np.random.default_rng(3).uniform(-1, 1, (50, 2))
    for v in (1, 2.5, -0.0, math.nan, True, np.float32(0.1), np.array(7.0)):
        env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 0, v)
        env.set_region("sense", 1, Disk((0.5, 0.5), 0.4), -3.0)
        got = env.values("sense", (np.ones(50),), pts, 0.0, np.arange(50), None)
        want = _eager_region_read(env, "sense", 1, pts)
        assert got.dtype == want.dtype and got.tobytes() == want.tobytes()


def test_one_channel_on_every_row_reads_that_channel():
    env = Environment().set("sense", 2.0, 2).set("sense", 1.0, 1)
    assert _read(env, "sense", (np.array([2.0, 2.0]),)).tolist() == [2.0, 2.0]
    assert _read(env, "sense", (np.array([2.0, 1.0]),)).tolist() == [2.0, 1.0]
    assert env.sourced("is-orange") and env.sourced("sense") and not env.sourced("coord")
    assert not Environment().sourced("sense")
