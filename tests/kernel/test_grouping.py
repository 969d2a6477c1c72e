"""Grouped async firing changes no result (grouping.py).

On a free-running blackboard platform the kernel defers the batches of
consecutive instants and runs them as one; every device must see what it
would have seen in its own instant's batch, so a grouped run is
bit-identical to an ungrouped one — across faults, sensors read per
instant, tuples, restriction and several exports, on a blackboard and on
neighbour tables (loss, noise, backoff, count weights).
"""

import numpy as np
import pytest

from proto_ref.kernel.engine import build_kernel
from proto_ref.kernel.faults import Add, Displace, Kill, Poke
from proto_ref.kernel.kernel import Kernel
from proto_ref.language.loader import parse
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment

from .fakes import python_loops

PROGRAMS = [
    "(distance-to (sense 1))",
    "(if (sense 1) (sum-hood (nbr-lag)) (max-hood (nbr (1st (coord)))))",
    "(tup (min-hood+ (+ (nbr (dt)) (nbr-range))) (vlen (disperse)))",
    "(rep x 0 (+ (max-hood (nbr x)) (sense 1)))",
]
FAULTS = (Kill(2.25, devices=(3, 4)), Displace(3.45, vector=(0.3, 0.0), devices=(5, 6, 7)),
          Add(4.15, positions=np.array([[1.0, 1.0], [2.0, 0.5]])),
          Poke(2.65, sensor="sense", value=1.0, devices=(10, 11), index=1))


def _run(program, platform="sim", faults=FAULTS, rounds=7, n=60, seed=5):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0, 4, (n, 2))
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
    k = build_kernel(parse(program), Medium.from_points(pos, 1.0, weights="mit"),
                     environment=env, rng=np.random.default_rng(seed), platform=platform,
                     faults=faults)
    tr = k.run(rounds)
    values = [np.asarray(r.value, dtype=float) for r in tr.rounds]
    stats = {key: v for key, v in k.stats.items() if key != "groups"}
    return values, [r.t for r in tr.rounds], tr.final.positions, stats, k.stats["groups"]


@pytest.mark.parametrize("platform", ["sim", "swarmbot", "topobo"])
@pytest.mark.parametrize("program", PROGRAMS)
def test_grouped_firing_is_bit_identical(monkeypatch, program, platform):
    grouped = _run(program, platform)
    assert 0 < grouped[4] < grouped[3]["batches"] / 2      # batches did run together
    monkeypatch.setattr(Kernel, "_static_groupable", lambda self: False)
    alone = _run(program, platform)
    assert alone[4] == 0
    for a, b in zip(grouped[0], alone[0]):
        np.testing.assert_array_equal(a, b)
    assert grouped[1] == alone[1] and grouped[3] == alone[3]
    np.testing.assert_array_equal(grouped[2], alone[2])


def test_random_programs_and_synchronous_platforms_are_not_grouped():
    assert _run("(rnd 0 1)", faults=())[4] == 0
    assert _run("(distance-to (sense 1))", platform="ideal", faults=())[4] == 0
    assert _run("(mov (disperse))", faults=())[4] == 0   # motion the program drives
    assert _run("(1st (coord))", platform="mica2", faults=())[4] == 0   # GPS fixes draw


def _grouped_and_alone(monkeypatch, program, platform, faults=FAULTS, rounds=7):
    grouped = _run(program, platform, faults=faults, rounds=rounds)
    with monkeypatch.context() as m:
        m.setattr(Kernel, "_static_groupable", lambda self: False)
        alone = _run(program, platform, faults=faults, rounds=rounds)
    return grouped, alone


@pytest.mark.parametrize("clock", [{"period_variance": 0.45}, {"tick": 0.25},
                                   {"period_variance": 0.3, "rate_variance": 0.2}])
def test_board_read_when_the_group_runs_is_what_each_instant_saw(monkeypatch, clock):
    """The board is read when a group runs, older segments through the rows its
    broadcasts replaced (grouping.Overwritten): varied periods make some
    devices broadcast twice in a window and new exports appear mid-window."""
    from proto_ref.platforms import load_platform

    p = load_platform("sim").with_(clock=clock)
    program = "(tup (sum-hood (nbr-lag)) (distance-to (sense 1)) (max-hood (nbr (mid))))"
    grouped, alone = _grouped_and_alone(monkeypatch, program, p)
    assert grouped[4] > 0 and alone[4] == 0
    for a, b in zip(grouped[0], alone[0]):
        np.testing.assert_array_equal(a, b)
    assert grouped[1] == alone[1] and grouped[3] == alone[3]


@pytest.mark.parametrize("timing", [{"exports": "triple"}, {"first_dt": "period"},
                                    {"nbr_lag": "period"}])
def test_timing_applied_batch_by_batch_is_not_grouped(monkeypatch, timing):
    """Triple runs, a first dt of one period and lags as dt are applied per
    batch (Kernel.execute): such a platform is not grouped, so it gives
    what it gives batch by batch (grouped, triple exports ran once)."""
    from proto_ref.platforms import load_platform

    p = load_platform("sim").with_(timing=timing)
    grouped, alone = _grouped_and_alone(monkeypatch, "(distance-to (sense 1))", p, faults=())
    assert grouped[4] == 0
    for a, b in zip(grouped[0], alone[0]):
        np.testing.assert_array_equal(a, b)


def test_board_reader_vouches_for_equal_slots_only_when_every_edge_is_equal():
    """``received.same`` of a grouped board read: the board's rows and the rows
    kept from before the window's broadcasts must both agree."""
    from types import SimpleNamespace

    from proto_ref.kernel.grouping import BoardJoin, Overwritten
    from proto_ref.kernel.store import SlotStore
    from proto_ref.kernel.topology import Topology

    n = 4
    board = SlotStore(n)
    rows = np.arange(n)
    for key in ("a", "b"):
        board.write(key, rows, np.array([1.0, 2.0, 3.0, 4.0]))
    stamps = np.zeros(n)
    topo = Topology.build(np.array([0, 1]), np.array([0, 2, 3]), np.array([2, 3, 3]))
    seg = SimpleNamespace(t=1.0, vec=np.zeros((topo.n_edges, 2)), weight=np.ones(topo.n_edges))
    join = BoardJoin([topo])
    kept = Overwritten(n)
    _hood, received = join.read([seg], board, stamps, kept, np.ones(n))
    assert received.same("a", "b")
    # device 3 broadcast after the segment's instant, "a" and "b" alike now, not before
    kept.save(board, stamps, np.array([3]), 1.5)
    kept.blocks["b"][3] = 9.0
    _hood, received = join.read([seg], board, stamps, kept, np.ones(n))
    assert not received.same("a", "b")
    a, b = received("a"), received("b")
    assert not np.array_equal(a[0], b[0]) and 9.0 in b[0]
    kept.blocks["b"][3] = kept.blocks["a"][3]
    assert join.read([seg], board, stamps, kept, np.ones(n))[1].same("a", "b")


def test_board_reader_hands_out_the_board_only_while_no_row_was_replaced():
    """``received.rows`` of a grouped board read: the board's own column when
    every edge reads the board as it is, None once a row read through the
    kept rows would differ."""
    from types import SimpleNamespace

    from proto_ref.kernel.grouping import BoardJoin, Overwritten
    from proto_ref.kernel.store import SlotStore
    from proto_ref.kernel.topology import Topology

    n = 4
    board = SlotStore(n)
    board.write("a", np.arange(n), np.array([1.0, 2.0, 3.0, 4.0]))
    board.write("p", np.arange(n), ())
    topo = Topology.build(np.array([0, 1]), np.array([0, 2, 3]), np.array([2, 3, 3]))
    seg = SimpleNamespace(t=1.0, vec=np.zeros((topo.n_edges, 2)), weight=np.ones(topo.n_edges))
    join, kept = BoardJoin([topo]), Overwritten(n)
    received = join.read([seg], board, np.zeros(n), kept, np.ones(n))[1]
    column, valid, index = received.rows("a")
    assert column is board.blocks["a"][:, 0].base or np.shares_memory(column, board.blocks["a"])
    np.testing.assert_array_equal(index, topo.dst)
    assert received.rows("p")[0] is None and received.rows("missing") is None
    kept.save(board, np.zeros(n), np.array([3]), 1.5)
    assert join.read([seg], board, np.zeros(n), kept, np.ones(n))[1].rows("a") is None


@pytest.mark.parametrize("platform,piece", [("swarmbot", 5), ("swarmbot", 1 << 13),
                                            ("topobo", 1 << 13), ("swarmbot", "loop")])
def test_a_groups_table_columns_are_what_each_instant_read(monkeypatch, platform, piece):
    """A table group's columns (grouping.TableJoin), copied at each member's
    instant and decoded when the group runs, against each member's batch read
    afresh at its instant (``Kernel._hood``): the same edges, measures and
    received values, bit for bit; and ``same`` says so exactly when two
    exports arrived identical. ``piece`` "loop": every batch joined by the
    compiled join's loop (run as Python: compiled_join.join_runs_py)."""
    from proto_ref.kernel import compiled, compiled_join, grouping
    from proto_ref.kernel.grouping import _concat

    if piece == "loop":
        monkeypatch.setattr(compiled, "may_compile", lambda backend: True)
        monkeypatch.setattr(compiled_join, "use_compiled_join", lambda backend, m: True)
        monkeypatch.setattr(compiled_join, "join_runs", compiled_join.join_runs_py)
        python_loops(monkeypatch)   # (the delivery's loops too, numba or not)
    else:
        monkeypatch.setattr(grouping, "PIECE", piece)   # records split a piece at a time

    fresh = []
    checked = [0]
    vouched = {True: 0, False: 0}
    lends = {True: 0, False: 0}     # by whether an empty export's (no column)
    defer = Kernel._defer_table

    def defer_table(self, rows, t):
        fresh.append(self._hood(rows, t))   # (an expiry at the same instant is a no-op)
        defer(self, rows, t)

    flush = Kernel.flush

    def checking_flush(self):
        join = self.group.table_join
        if join is not None:
            assert join.selfs_done == (piece == "loop")   # (the loop's self edges)
            reads = fresh[-len(self.group.segments):]
            hood, received = join.read()
            for name in ("indptr", "src", "dst", "is_self", "vec", "lag", "weight"):
                parts = [getattr(h, name) for h, _r in reads]
                if name == "indptr":
                    off = np.cumsum([0] + [p[-1] for p in parts])
                    want = np.concatenate([p[:-1] + o for p, o in zip(parts, off)] + [[off[-1]]])
                elif name == "src":
                    off = np.cumsum([0] + [h.n for h, _r in reads])
                    want = np.concatenate([p + o for p, o in zip(parts, off)])
                else:
                    want = np.concatenate(parts)
                np.testing.assert_array_equal(getattr(hood, name), want, err_msg=name)
            keys = list(self.table.keys)
            got = {}
            for key in keys:
                a = received(key)
                per = [r(key) for _h, r in reads]
                assert (a is None) == (per[0] is None)
                if a is None:
                    continue
                want_v, want_ok = _concat([p[0] for p in per]), np.concatenate([p[1] for p in per])
                for x, y in zip(a[0] if isinstance(a[0], tuple) else (a[0],),
                                want_v if isinstance(want_v, tuple) else (want_v,)):
                    np.testing.assert_array_equal(x, y)
                np.testing.assert_array_equal(a[1], want_ok)
                # ``every`` vouches exactly for a validity of every other edge
                every = bool(np.array_equal(want_ok, ~hood.is_self))
                assert received.every(key) == every, key
                vouched[every] += 1
                lent = received.rows(key)
                if lent is not None:   # (a scalar or empty export: lent in edge order)
                    column, valid, index = lent     # (over the edges: no index)
                    other = ~hood.is_self
                    assert index is None
                    np.testing.assert_array_equal(valid[other], a[1][other])
                    if column is not None:
                        np.testing.assert_array_equal(column[other], a[0][other])
                    lends[column is None] += 1
                got[key] = a
            for k1 in got:
                for k2 in got:
                    v1, v2 = got[k1], got[k2]
                    cols1 = v1[0] if isinstance(v1[0], tuple) else (v1[0],)
                    cols2 = v2[0] if isinstance(v2[0], tuple) else (v2[0],)
                    identical = (len(cols1) == len(cols2) and np.array_equal(v1[1], v2[1])
                                 and all(np.array_equal(np.asarray(x, float).view(np.int64),
                                                        np.asarray(y, float).view(np.int64))
                                         for x, y in zip(cols1, cols2))
                                 and join.shapes[k1] == join.shapes[k2])
                    assert received.same(k1, k2) == identical, (k1, k2)
            checked[0] += 1
        flush(self)

    monkeypatch.setattr(Kernel, "_defer_table", defer_table)
    monkeypatch.setattr(Kernel, "flush", checking_flush)
    _run("(tup (distance-to (sense 1)) (max-hood (nbr (1st (coord)))))", platform, rounds=5)
    assert checked[0] > 5
    # (an nbr in a branch not every device takes: some exports absent)
    _run("(if (sense 1) (max-hood (nbr (dt))) (sum-hood (nbr-range)))",
         platform, rounds=3)
    assert vouched[True] and vouched[False], vouched
    assert lends[True] and lends[False], lends
