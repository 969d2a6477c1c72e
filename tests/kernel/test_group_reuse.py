"""What a grouped async run (grouping.py) reuses between its members and
between recurring groups changes no value: a sensor of time read member by
member without the sensor cache, a recurring group's static readings kept
by its joined rows, the board reader's ``every``, the recorded counts of
``flush``'s ``_Behind``."""

import numpy as np

from proto_ref.kernel import kernel as K
from proto_ref.kernel.engine import build_kernel
from proto_ref.kernel.grouping import Overwritten
from proto_ref.kernel.sensing import SensorCache
from proto_ref.kernel.store import SlotStore
from proto_ref.language.loader import parse
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment

PROGRAM = "(+ (distance-to (sense 1)) (hood-radius))"


def _moving(p, t):
    """A source region that moves at t = 3 (a sensor of place and time)."""
    return p[:, 0] < (1.0 if t < 3.0 else 2.5)


def _run(region, rounds=8, n=80, seed=3):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 4, (n, 2))
    env = Environment().set_region("sense", 1, region)
    k = build_kernel(parse(PROGRAM), Medium.from_points(pos, 1.0, weights="mit"),
                     environment=env, rng=np.random.default_rng(seed), platform="sim")
    tr = k.run(rounds)
    return [np.asarray(r.value).tobytes() for r in tr.rounds], k


def test_a_sensor_of_time_is_read_member_by_member_without_the_cache(monkeypatch):
    reads = []
    raw = K.Kernel._sense_raw
    monkeypatch.setattr(K.Kernel, "_sense_raw",
                        lambda self, *a: reads.append((a[0], a[4:])) or raw(self, *a))
    got, k = _run(_moving)
    assert k.stats["groups"] > 0
    assert ("sense", (False,)) in reads           # not asked of the cache
    # the cache asked of every member, as before: the same values
    monkeypatch.setattr(SensorCache, "never_kept", lambda self, *a: False)
    assert _run(_moving)[0] == got


def test_a_recurring_group_keeps_its_static_readings(monkeypatch):
    hits = []
    kept = K.DeviceBatch._kept_reading

    def counted(self, *a):
        got = kept(self, *a)
        if isinstance(self, K.GroupBatch) and got is not None:
            hits.append(a[0])
        return got
    monkeypatch.setattr(K.DeviceBatch, "_kept_reading", counted)
    got, _k = _run(lambda p: p[:, 0] < 1.0)
    assert "hood-radius" in hits and "sense" in hits
    # read afresh by every group: the same values
    monkeypatch.setattr(K.DeviceBatch, "_kept_reading", lambda self, *a: None)
    assert _run(lambda p: p[:, 0] < 1.0)[0] == got


def test_never_kept_says_which_readings_the_cache_never_keeps():
    env = Environment().set_region("sense", 1, _moving).set_region("sense", 2,
                                                                   lambda p: p[:, 0] < 1.0)
    cache = SensorCache(env)
    rows = np.arange(4)
    assert cache.never_kept("sense", (np.full(4, 1.0),), rows)       # a source of time
    assert not cache.never_kept("sense", (np.full(4, 2.0),), rows)   # of place alone
    assert not cache.never_kept("sense", (np.array([1.0, 2.0, 1.0, 2.0]),), rows)  # both
    assert cache.never_kept("speed", (), rows)                       # not a static default
    assert not cache.never_kept("hood-radius", (), rows)


def test_the_kept_rows_validity_is_known_from_the_saves():
    board = SlotStore(6)
    board.write("a", np.arange(6), np.arange(6.0), np.array([1, 1, 1, 0, 1, 1], dtype=bool))
    board.write("b", np.arange(6), np.arange(6.0))
    kept = Overwritten(6)
    kept.save(board, np.zeros(6), np.array([0, 1]), 1.0)
    assert kept.all_valid("a") and kept.all_valid("b")
    kept.save(board, np.zeros(6), np.array([3, 4]), 2.0)
    assert not kept.all_valid("a") and kept.all_valid("b")
    # what the saves' rows read
    for key in ("a", "b"):
        assert kept.all_valid(key) == all(kept.valid[key][r].all() for _t, r in kept.saved)
    kept.clear()
    assert kept.all_valid("a")


class _Clocks:
    def __init__(self, count):
        self.count, self.serial = count, 0


class _Seg:
    def __init__(self, rows):
        self.rows = np.asarray(rows)


def test_behind_counts_what_the_later_members_have_not_recorded():
    rng = np.random.default_rng(0)
    count = rng.integers(0, 5, 20)
    segs = [_Seg(r) for r in np.array_split(rng.permutation(20), 4)]
    clocks = _Clocks(count)
    behind = K._Behind(clocks, segs)
    for i in range(len(segs)):
        behind.at(i)
        b = np.zeros(20, dtype=np.int64)
        for later in segs[i + 1:]:
            b[later.rows] = 1
        np.testing.assert_array_equal(behind.recorded(), count - b)
    clocks.serial += 1   # a clock moved: made afresh
    clocks.count = count = count + 1
    np.testing.assert_array_equal(behind.recorded(), count)
