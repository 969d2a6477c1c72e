"""A static (blackboard) batch's hood and reader: what they defer or answer
once per batch is what the eager versions gave (topology.py, kernel._hood)."""

import numpy as np
import pytest

from proto_ref.kernel import topology
from proto_ref.kernel.engine import build_kernel
from proto_ref.language.loader import parse
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment


def _kernel(program="(distance-to (sense 1))", n=80, platform="ideal", seed=5):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 4, (n, 2))
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
    return build_kernel(parse(program), Medium.from_points(pos, 1.0, weights="mit"),
                        environment=env, rng=np.random.default_rng(seed), platform=platform)


@pytest.fixture
def many_blocks(monkeypatch):
    monkeypatch.setattr(topology.block_bounds, "__defaults__", (60,))


def test_medium_weights_are_gathered_when_first_read(many_blocks):
    k = _kernel()
    k.run(2)
    parts = k._hood(np.arange(k.n), float(k.t), blocked=True)
    assert len(parts) > 2
    weights = k.weights_now()
    for _rows, _bounds, hood, _received in parts:
        assert hood._weight is None and hood._weight_make is not None   # not made yet
        got = hood.weight
        assert got.dtype == np.float64
        np.testing.assert_array_equal(got, weights[hood.dst])
        assert hood.weight is got                                        # made once


def test_a_given_weight_array_is_kept_as_given():
    topo = topology.Topology.of_csr(np.arange(3), np.array([0, 2, 3, 5]),
                                    np.array([0, 0, 1, 2, 2]), np.array([0, 1, 1, 2, 0]))
    w = np.arange(5.0)
    hood = topo.hood(np.zeros((5, 2)), np.zeros(5), w)
    assert hood.weight is w
    hood.weights_at(np.array([0]), lambda: np.array([9.0]))    # (a table group's self edges)
    assert hood.weight[0] == 9.0


def test_a_blackboard_vouches_every_edge_only_when_every_value_is_valid(many_blocks):
    k = _kernel()
    k.run(3)
    rows = np.arange(k.n)
    parts = k._hood(rows, float(k.t), blocked=True)
    keys = list(k.outbox.blocks)
    assert keys
    for _rows, _bounds, hood, received in parts:
        for key in keys:
            _vals, ok = received(key)
            assert received.every(key)
            assert ok[~hood.is_self].all()
    assert not parts[0][3].every("no such slot")
    # one device's value invalid: a new batch's reader no longer vouches
    key = keys[0]
    k.outbox.valid[key][7] = False
    parts = k._hood(rows, float(k.t), blocked=True)
    hears_7 = False
    for _rows, _bounds, hood, received in parts:
        assert not received.every(key)
        _vals, ok = received(key)
        hears_7 |= bool((~ok & (hood.dst == 7) & ~hood.is_self).any())
    assert hears_7
