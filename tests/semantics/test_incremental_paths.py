"""The partial rounds' ways of cutting a batch (runs of consecutive rows or
one gather, self edges placed from the rows or gathered) and of reading
sensors (cut from this round's readings of every point, or read) give the
trace of whole rounds, bit for bit (semantics/incremental.py)."""

import numpy as np
import pytest

from proto_ref.language.loader import parse
from proto_ref.semantics import incremental, reference
from proto_ref.space.sensors import Environment

from .helpers import TinyMedium
from .test_incremental import PROGRAMS, _same, _trace, partial  # noqa: F401


@pytest.mark.parametrize("name", sorted(PROGRAMS))
@pytest.mark.parametrize("run_edges", [0, 10 ** 9])      # always slices / always a gather
@pytest.mark.parametrize("self_off", [True, False])
def test_every_way_of_cutting_a_batch_is_the_whole_round(name, run_edges, self_off,
                                                         monkeypatch, partial):
    monkeypatch.setattr(incremental, "RUN_EDGES", run_edges)
    if not self_off:
        monkeypatch.setattr(incremental.Incremental, "_self_offsets", lambda self, hood: None)
    src = PROGRAMS[name]
    _same(_trace(src, False, moves_at=9), _trace(src, True, moves_at=9))
    assert partial["rounds"] > 0


def test_edge_runs_cover_the_rows_edges_in_order(monkeypatch):
    indptr = np.array([0, 2, 5, 5, 9, 10, 13])
    rows = np.array([0, 1, 3, 4, 5])
    assert incremental._edge_runs(rows, indptr, 13) is None      # short runs: a gather
    monkeypatch.setattr(incremental, "RUN_EDGES", 1)
    runs = incremental._edge_runs(rows, indptr, 13)
    assert runs == [(0, 5), (5, 13)]
    edges = np.concatenate([np.arange(indptr[r], indptr[r + 1]) for r in rows])
    assert np.array_equal(np.concatenate([np.arange(i, j) for i, j in runs]), edges)


def _counting_region(calls):
    def region(p):                      # of place alone
        calls.append(p.shape[0])
        return p[:, 0] < 1.5
    return region


def test_a_sensor_of_place_alone_is_read_by_whole_rounds_only(partial):
    """Its reading at a point never changes on a medium that did not move:
    the partial rounds take the logged one, and the trace is the same."""
    pts = np.random.default_rng(3).uniform(0, 8, (60, 2))
    traces, calls = [], []
    for inc in (False, True):
        calls.append([])
        env = Environment().set_region("sense", 1, _counting_region(calls[-1]))
        traces.append(reference.run(parse(PROGRAMS["distance-to"]), TinyMedium(pts, 2.0),
                                    rounds=30, environment=env, incremental=inc))
    _same(*traces)
    assert partial["rounds"] > 0
    assert len(calls[0]) == 30                        # every round reads it once
    assert len(calls[1]) == 30 - partial["rounds"]    # the whole rounds only


def test_a_source_of_time_is_read_over_every_point_only(partial):
    """Re-read over every point for the dirty set, and a partial round's
    points take their readings from that reading: never read by rows."""
    pts = np.random.default_rng(3).uniform(0, 8, (60, 2))
    traces, calls = [], []
    for inc in (False, True):
        calls.append([])

        def region(p, t, seen=calls[-1]):
            seen.append(p.shape[0])
            return (p[:, 0] < 1.5) if t < 9 else (p[:, 0] > 6.5)
        env = Environment().set_region("sense", 1, incremental.pure(region))
        traces.append(reference.run(parse(PROGRAMS["distance-to"]), TinyMedium(pts, 2.0),
                                    rounds=30, environment=env, incremental=inc))
    _same(*traces)
    assert partial["rounds"] > 0
    assert set(calls[1]) == {60} and len(calls[1]) >= 30


def test_timeless_tells_sources_of_place_from_sources_of_time():
    env = (Environment().set_region("sense", 1, lambda p: p[:, 0] < 1)
           .set_region("sense", 2, incremental.pure(lambda p, t: p[:, 0] < t))
           .set("speed", lambda p: p[:, 0]))
    assert incremental._timeless(env, "sense") is False       # channel 2 is of time
    assert incremental._timeless(Environment().set_region("sense", 1, lambda p: p[:, 0] < 1),
                                 "is-orange")
    assert incremental._timeless(env, "speed") and incremental._timeless(env, "coord")
    assert not incremental._timeless(Environment().set("speed", lambda p, t: p[:, 0] * t),
                                     "speed")


@pytest.mark.parametrize("plus", [True, False])
@pytest.mark.parametrize("present", ["all", "some"])
@pytest.mark.parametrize("listed", [True, False])
def test_a_summary_counts_the_same_edges_whether_the_hood_lists_its_self_edges(
        plus, present, listed):
    """min-hood(+)/max-hood(+) on a row subset (which lists its self
    edges) are np.where over the mask, bit for bit, nan and -0.0 too."""
    from proto_ref.language.prim_impl import hood as H
    from proto_ref.runtime import Neighbourhood

    rng = np.random.default_rng(5)
    deg = rng.integers(1, 6, 40)
    indptr = np.concatenate([[0], np.cumsum(deg)])
    e = int(indptr[-1])
    self_edges = indptr[:-1] + rng.integers(0, deg)
    is_self = np.zeros(e, dtype=bool)
    is_self[self_edges] = True
    whole = Neighbourhood(n=40, indptr=indptr, src=np.repeat(np.arange(40), deg),
                          dst=rng.integers(0, 40, e), vec=np.zeros((e, 2)), lag=np.zeros(e),
                          weight=np.ones(e), is_self=is_self)
    sub = incremental.RowsHood(whole, np.arange(40), self_edges - indptr[:-1])
    assert np.array_equal(sub.is_self, is_self) and np.array_equal(sub.self_edges, self_edges)
    values = rng.normal(size=e)
    values[::7], values[::11] = np.nan, -0.0
    valid = np.ones(e, dtype=bool) if present == "all" else rng.random(e) < 0.7
    hood = sub if listed else whole
    for largest, ident in ((False, np.inf), (True, -np.inf)):
        want = H._segment_reduce(np.maximum if largest else np.minimum,
                                 np.where(H._mask(whole, valid, plus), values, ident),
                                 indptr, ident)
        got = H._extremum(values, hood, valid, plus=plus, largest=largest)
        assert np.array_equal(got.view(np.uint64), want.view(np.uint64))


def test_two_valued_is_one_value_on_the_self_edges_and_one_elsewhere_by_bits():
    two = incremental._two_valued
    is_self = np.array([True, False, False, True, False])
    got = two(np.where(is_self, 0.0, 1.0), is_self)
    assert got == (0.0, 1.0)
    assert two(np.where(is_self, -0.0, 1.0), is_self)[0].tobytes() == np.float64(-0.0).tobytes()
    assert two(np.array([0.0, 1.0, 1.0, -0.0, 1.0]), is_self) is None     # -0.0 is not 0.0
    assert two(np.array([0.0, 1.0, 2.0, 0.0, 1.0]), is_self) is None
    nan = two(np.where(is_self, np.nan, 1.0), is_self)                    # nan equals itself
    assert np.isnan(nan[0]) and nan[1] == 1.0
    assert two(np.ones(3), np.zeros(3, dtype=bool)) == (0.0, 1.0)        # no self edge
    assert two(np.zeros(0), np.zeros(0, dtype=bool)) == (0.0, 0.0)


def test_a_whole_rounds_blocks_list_their_self_edges_only_when_each_row_has_one():
    from proto_ref.runtime import Neighbourhood
    from proto_ref.semantics.reference import _listing_self_edges

    def hood(src, dst):
        src, dst = np.array(src), np.array(dst)
        indptr = np.searchsorted(src, np.arange(3 + 1))
        e = src.size
        return Neighbourhood(n=3, indptr=indptr, src=src, dst=dst, vec=np.zeros((e, 2)),
                             lag=np.zeros(e), weight=np.ones(e))
    h = _listing_self_edges(hood([0, 0, 1, 1, 2], [0, 1, 0, 1, 2]))
    assert np.array_equal(h.self_edges, [0, 3, 4]) and np.array_equal(h.self_rows, [0, 1, 2])
    missing = _listing_self_edges(hood([0, 0, 1, 2], [0, 1, 0, 2]))     # row 1: no self edge
    assert getattr(missing, "self_edges", None) is None


def test_whole_rounds_of_many_blocks_are_the_unblocked_rounds(monkeypatch):
    from proto_ref import runtime
    from .test_incremental import _bits

    src = PROGRAMS["branches"]
    one = _trace(src, False, moves_at=9)
    monkeypatch.setattr(runtime, "BLOCK_EDGES", 40)
    many = _trace(src, False, moves_at=9)
    assert many.info["blocks"] > 3
    for a, b in zip(one.rounds, many.rounds):
        assert np.array_equal(_bits(a.value), _bits(b.value))
