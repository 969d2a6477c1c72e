"""The kernel's fast paths change no result.

Slices for contiguous rows in the slot stores, readings of static sensors
kept between rounds (sensing.py), and the gathers skipped when every
sender is present or every value is the same age are performance only:
each is compared here with the general path, bit for bit.
"""

import numpy as np
import pytest

from proto_ref.kernel.engine import build_kernel
from proto_ref.kernel.faults import Add, Displace, Kill, MoveSource, Poke
from proto_ref.kernel.store import SlotStore, span_of
from proto_ref.language.loader import parse
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment


def _stores(rows, value, mask, n=12):
    """The same writes through the fast path (rows as given) and the general
    one (a permutation of them: no slice applies)."""
    fast, slow = SlotStore(n), SlotStore(n)
    order = np.arange(len(rows))[::-1]
    fast.write("k", rows, value, mask)
    flip = tuple(v[order] for v in value) if isinstance(value, tuple) else value[order]
    slow.write("k", rows[order], flip, None if mask is None else mask[order])
    return fast, slow


# a scalar, a pair, a 1-tuple, and the empty tuple a measure's presence exports
@pytest.mark.parametrize("value", [np.arange(5.0), (np.arange(5.0), -np.arange(5.0)),
                                   (np.arange(5.0),), ()])
@pytest.mark.parametrize("mask", [None, np.array([1, 0, 1, 1, 0], bool)])
def test_slot_store_slices_agree_with_fancy_indexing(value, mask):
    rows = np.arange(3, 8)
    assert span_of(rows) == slice(3, 8) and span_of(rows[::-1]) is None
    fast, slow = _stores(rows, value, mask)
    np.testing.assert_array_equal(fast.blocks["k"], slow.blocks["k"])
    np.testing.assert_array_equal(fast.valid["k"], slow.valid["k"])
    a, va = fast.read("k", rows)
    b, vb = slow.read("k", rows)
    np.testing.assert_array_equal(va, vb)
    for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
        np.testing.assert_array_equal(x, y)
        x[:] = 99.0   # a read is a copy: the store does not change
    np.testing.assert_array_equal(fast.blocks["k"], slow.blocks["k"])
    # copy_rows stores what a read and a write would
    out1, out2 = SlotStore(12), SlotStore(12)
    out1.write("k", np.arange(12), tuple(np.full(12, 7.0) for _ in value)
               if isinstance(value, tuple) else np.full(12, 7.0))
    out2.write("k", np.arange(12), tuple(np.full(12, 7.0) for _ in value)
               if isinstance(value, tuple) else np.full(12, 7.0))
    for sel in (rows, np.array([7, 3, 5])):
        out1.copy_rows(slow, "k", sel)
        out2.write("k", sel, *slow.read("k", sel))
        np.testing.assert_array_equal(out1.blocks["k"], out2.blocks["k"])
        np.testing.assert_array_equal(out1.valid["k"], out2.valid["k"])


class _Uncached:
    """A sensor cache that never keeps a reading (the general path)."""

    def read(self, name, args, rows, version, compute, compute_all=None):
        return compute()


PROGRAM = "(tup (distance-to (sense 1)) (sum-hood (nbr (area))) (1st (coord)) (mid) (sense 2))"


def _run(platform, faults, cached, env_fn, rounds=8):
    rng = np.random.default_rng(4)
    pos = rng.uniform(0, 4, (70, 2))
    k = build_kernel(parse(PROGRAM), Medium.from_points(pos, 1.0, weights="mit"),
                     environment=env_fn(), rng=np.random.default_rng(4), platform=platform,
                     faults=faults)
    if not cached:
        k.sensor_cache = _Uncached()
    tr = k.run(rounds)
    return tr, k


def _static_env():
    return (Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
            .set("sense", 0.5, 2))


def _timed_env():
    # a source that moves with time: never kept
    return Environment().set_region("sense", 1, lambda p, t: p[:, 0] < 0.5 + 0.3 * t)


FAULTS = (Kill(2.25, devices=(3, 4)), Displace(3.45, vector=(0.3, 0.0), devices=(5, 6, 7)),
          Add(4.15, positions=np.array([[1.0, 1.0], [2.0, 0.5]])),
          Poke(2.65, sensor="sense", value=1.0, devices=(10, 11), index=1),
          MoveSource(5.05, sensor="sense", index=1, region=lambda p: p[:, 0] > 3.0))


@pytest.mark.parametrize("platform", ["ideal", "sim", "swarmbot", "mica2"])
@pytest.mark.parametrize("env_fn", [_static_env, _timed_env])
def test_kept_sensor_readings_are_bit_identical(platform, env_fn):
    a, ka = _run(platform, FAULTS, True, env_fn)
    b, kb = _run(platform, FAULTS, False, env_fn)
    assert ka.stats == kb.stats and len(a.rounds) == len(b.rounds)
    for ra, rb in zip(a.rounds, b.rounds):
        for x, y in zip(ra.value, rb.value):
            np.testing.assert_array_equal(x, y)
        np.testing.assert_array_equal(ra.positions, rb.positions)
    if env_fn is _static_env:
        assert ka.sensor_cache.kept   # readings were kept
        if platform in ("sim", "swarmbot"):
            # free-running batches do not recur: read once over the swarm
            assert ka.sensor_cache.swarm


def test_a_moved_source_is_read_afresh():
    # the cache must not hide MoveSource: devices right of x = 3 become sources
    tr, _k = _run("ideal", (MoveSource(3.5, sensor="sense", index=1,
                                       region=lambda p: p[:, 0] > 3.0),), True, _static_env)
    pos = tr.final.positions
    d = np.asarray(tr.final.value[0])
    np.testing.assert_array_equal(d[pos[:, 0] > 3.0], 0.0)
    assert (d[pos[:, 0] < 1.0] > 0).all()


@pytest.mark.parametrize("dim", [1, 2, 3])
def test_pairs_among_are_the_distance_matrix_pairs(dim):
    from proto_ref.kernel.radio import pairs_among, pairs_within

    rng = np.random.default_rng(dim)
    pts = rng.uniform(0, 5, (300, dim))
    pts[10] = pts[11]            # two devices on the same spot are neighbours
    pts[20] = pts[21] + 1.0 / np.sqrt(dim)   # about exactly at range
    q, p, _d = pairs_within(pts, pts, 1.0)
    keep = q != p
    a, b = pairs_among(pts, 1.0)
    np.testing.assert_array_equal(a, q[keep])
    np.testing.assert_array_equal(b, p[keep])


@pytest.mark.parametrize("n", [7, 1000, 1 << 16, (1 << 16) + 1, 300_000])
def test_stable_order_is_the_stable_argsort(n):
    from proto_ref.kernel.neighbourhood import stable_order

    ids = np.random.default_rng(n).integers(0, n, 5000)
    np.testing.assert_array_equal(stable_order(ids, n), np.argsort(ids, kind="stable"))


def test_a_swarm_reading_copies_the_positions_only_for_user_code():
    """A reading over the whole swarm (``Kernel._read_swarm``) hands a sensor
    with sources (user code, which may write) a copy of the positions, and a
    default reading read-only views: neither can change the kernel's."""
    seen = []

    def region(p):
        seen.append(p)
        p[:, 0] += 100.0          # (a source that writes what it is given)
        return p[:, 0] < 101.0
    k = build_kernel(parse("(sense 1)"), Medium.from_points(
        np.random.default_rng(4).uniform(0, 4, (70, 2)), 1.0, weights="mit"),
        environment=Environment().set_region("sense", 1, region),
        rng=np.random.default_rng(4), platform="ideal")
    before = k.positions.copy()
    got = k._read_swarm("sense", (np.ones(70),), 0.0, k.weights_now())()
    assert seen and seen[-1] is not k.positions and np.array_equal(k.positions, before)
    assert np.array_equal(got, (before[:, 0] < 1.0).astype(float))
    hood = k._read_swarm("hood-radius", (), 0.0, k.weights_now())()
    area = k._read_swarm("area", (), 0.0, k.weights_now())()
    assert np.array_equal(hood, np.full(70, 1.0))
    assert np.array_equal(area, k.weights_now()) and area.flags.writeable
