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
