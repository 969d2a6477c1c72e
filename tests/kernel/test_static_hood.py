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


def test_exact_vectors_are_made_when_first_read(many_blocks):
    k = _kernel()
    k.run(2)
    eager = k._hood(np.arange(k.n), float(k.t))[0]
    parts = k._hood(np.arange(k.n), float(k.t), blocked=True)
    assert len(parts) > 2
    again = k._hood(np.arange(k.n), float(k.t), blocked=True)
    for (_r, (b0, b1), hood, _rec), (_r2, _b2, hood2, _rec2) in zip(parts, again):
        assert hood.vec_lazy is not None                 # not made yet
        assert hood2.vec_key is hood.vec_key             # one object while nothing moved
        e0, e1 = int(eager.indptr[b0]), int(eager.indptr[b1])
        got = hood.vec
        np.testing.assert_array_equal(got.view(np.int64), eager.vec[e0:e1].view(np.int64))
        assert hood.vec is got and hood.vec_lazy is None
        np.testing.assert_array_equal(hood.range, topology.norms(got))


def _vectors(p, dst, k):
    with np.errstate(invalid="ignore"):
        return np.take(p, dst, axis=0) - np.repeat(p, k, axis=0)


def test_lazy_ranges_are_the_vectors_ranges_bits():
    jit = pytest.importorskip("proto_ref.vm.backends.jit")
    if not jit.HAVE_NUMBA:
        pytest.skip("numba not installed")
    rng = np.random.default_rng(3)
    pos = rng.normal(0, 1e3, (40, 2))
    pos[3] = [np.inf, 1.0]          # an inf and a nan give a nan range: left to numpy
    pos[5] = [-0.0, 0.0]
    indptr = np.arange(0, 41 * 6, 6)[:41]
    dst = rng.integers(0, 40, indptr[-1])
    dst[indptr[3]] = 3              # (inf - inf: a nan range)
    rows = np.arange(40)
    topo = topology.Topology.of_csr(rows, indptr, np.repeat(rows, 6), dst)
    m = type("M", (), {"use_jit": True})()
    for p in (pos, np.where(np.isfinite(pos), pos, 0.0)):
        lazy = topology.LazyVectors(lambda p=p: _vectors(p, dst, 6), p, rows, topo.indptr,
                                    topo.dst)
        hood = topo.hood(lazy, np.zeros(len(dst)), np.ones(len(dst)))
        hood._memo = [None, None]
        got = jit.hood_range(m, hood)
        with np.errstate(invalid="ignore"):
            want = topology.norms(lazy())
        np.testing.assert_array_equal(got.view(np.int64), want.view(np.int64))
        assert jit.hood_range(m, hood) is got          # kept by the vectors' object


def test_a_recurring_batch_reads_a_static_sensor_once(monkeypatch):
    from proto_ref.kernel.kernel import Kernel

    k = _kernel("(+ (distance-to (sense 1)) (hood-radius))")
    reads = []
    raw = Kernel._sense_raw
    monkeypatch.setattr(Kernel, "_sense_raw", lambda self, *a: reads.append(a[0]) or raw(self, *a))
    k.run(6)
    assert sorted(reads) == ["hood-radius", "sense"]     # kept after the first round
    # a reading with arguments that could change in place is not kept
    batch = next(iter(k._sensed.values()))[0]
    from proto_ref.kernel.kernel import DeviceBatch

    b = DeviceBatch(k, batch, k.t, None, None, None, None)
    ch = np.ones(k.n)
    first = b.sensors("sense", (ch,))
    assert b.sensors("sense", (ch,)) is not first
    assert reads.count("sense") == 3


def test_a_kept_sensor_reading_is_one_read_only_copy_of_the_fresh_one():
    from proto_ref.kernel.kernel import DeviceBatch

    k = _kernel("(+ (distance-to (sense 1)) (hood-radius))")
    k.run(3)
    rows = next(iter(k._sensed.values()))[0]
    b = DeviceBatch(k, rows, k.t, None, None, None, None)
    got = b.sensors("hood-radius")
    assert b.sensors("hood-radius") is got             # handed out itself, no view a round
    assert not got.flags.writeable                     # a write raises, never reaches a round
    fresh = k._sense_raw("hood-radius", (), rows, k.t)
    assert fresh is not got and fresh.flags.writeable
    np.testing.assert_array_equal(got, fresh)
