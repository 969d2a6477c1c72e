"""The kernel's behaviours: clocks, batches, radio, capacity, backoff, faults."""

import math

import numpy as np
import pytest

from proto_ref.kernel.clocks import Clocks
from proto_ref.kernel.faults import Add, Displace, Kill, MoveSource, Poke
from proto_ref.kernel.kernel import Kernel
from proto_ref.kernel.radio import Backoff, CommGraph, airtime, layout, message_bytes, packets_for
from proto_ref.platforms import load_platform
from proto_ref.space.manifold import Box, Manifold

from .fakes import Counter, Gradient

IDEAL, SIM = load_platform("ideal"), load_platform("sim")
TABLE = SIM.with_(neighbours={"discovery": "table"})


def line(n, spacing=0.5):
    return np.stack([np.arange(n) * spacing, np.zeros(n)], axis=1)


# ---------------------------------------------------------------- clocks

def test_synchronous_clocks_fire_together_at_k_periods():
    k = Kernel(Counter(), line(5), platform=IDEAL, radius=1.0)
    tr = k.run(4)
    assert [r.t for r in tr.rounds] == [0.0, 1.0, 2.0, 3.0]
    assert k.stats["batches"] == 4 and k.stats["executions"] == 20
    dt = tr.rounds[0].value[2], tr.rounds[1].value[2]
    assert np.all(dt[0] == 0) and np.all(dt[1] == 1.0)


def test_random_phases_and_period_and_rate_variance():
    spec = SIM.with_(clock={"period_variance": 0.1, "rate_variance": 0.2, "tick": 0.0}).clock
    c = Clocks(2000, spec, np.random.default_rng(0))
    c.start(np.arange(2000), 0.0)
    assert 0 <= c.phase.min() and c.phase.max() < 1.0 and c.phase.std() > 0.25
    assert np.all(np.abs(c.period - 1) <= 0.1) and c.period.std() > 0.04
    assert np.all(np.abs(c.rate - 1) <= 0.2)
    dt, first = c.fire(np.arange(2000), 0.0)
    assert first.all() and np.all(dt == 0)
    dt, first = c.fire(np.arange(2000), 1.0)
    assert not first.any() and np.allclose(dt, c.period * c.rate)   # dt in the device's clock
    assert np.allclose(c.send_at, 1.0 + c.period / 2)               # halfway to the next


def test_free_running_devices_batch_by_tick_and_each_runs_its_rounds():
    k = Kernel(Counter(), np.random.default_rng(0).uniform(0, 3, (100, 2)), platform=SIM,
               radius=1.0, rng=np.random.default_rng(1))
    tr = k.run(6)
    assert len(tr.rounds) == 6
    assert np.all(k.clocks.count == 6)
    assert np.array_equal(tr.final.value[0], np.full(100, 6.0))   # each reports its own 6th
    assert k.stats["batches"] <= 6 * 11   # period / tick batches per round, not one per device


# ---------------------------------------------------------------- radio

def test_exports_broadcast_halfway_reach_neighbours_next_round():
    k = Kernel(Counter(), line(3), platform=IDEAL.with_(neighbours={"discovery": "table"},
                                                        ), radius=0.6)
    tr = k.run(3)
    heard = [r.value[1] for r in tr.rounds]
    assert list(heard[0]) == [0, 0, 0]          # nothing received before the first round
    assert list(heard[1]) == [1, 2, 1]          # ends hear one neighbour, the middle two


def test_line_of_sight_blocks_through_obstacles():
    room = Manifold.from_spec({"kind": "box", "lo": [0, 0], "hi": [4, 4],
                               "obstacles": [{"kind": "box", "lo": [1.9, 0], "hi": [2.1, 4]}]})
    comm = load_platform("swarmbot").comm
    g = CommGraph(comm, 1.0, room)
    pos = np.array([[1.6, 2.0], [2.4, 2.0], [1.6, 2.5]])
    q, j, _ = g.links(pos, np.ones(3, bool), np.arange(3))
    pairs = set(zip(q.tolist(), j.tolist()))
    assert (0, 2) in pairs and (0, 1) not in pairs and (1, 0) not in pairs


def test_wired_links_at_most_four_nearest():
    pos = np.random.default_rng(2).uniform(0, 3, (60, 2))
    g = CommGraph(load_platform("topobo").comm, 1.0)
    q, j, _ = g.links(pos, np.ones(60, bool), np.arange(60))
    deg = np.bincount(q, minlength=60)
    assert deg.max() <= 4 and deg.mean() > 3
    assert set(zip(q.tolist(), j.tolist())) == set(zip(j.tolist(), q.tolist()))  # symmetric


def test_packets_and_bandwidth():
    mica = load_platform("mica2").comm
    assert packets_for(1, mica) == 1 and packets_for(6, mica) == 1   # 8 + 24 bytes
    assert packets_for(7, mica) == 2
    sizes = layout("mica2")    # 8-bit layout: 2-byte id, 2-byte stamp, 4+1 per number
    assert message_bytes(3, sizes, coordinates=2) == 2 + 2 + 8 + 15
    assert packets_for(5, mica, 0, sizes) == 1 and packets_for(6, mica, 0, sizes) == 2
    assert math.isclose(airtime(3, mica), 3 / (19200 / 256))
    assert packets_for(1000, IDEAL.comm) == 1 and airtime(5, IDEAL.comm) == 0


def test_multi_packet_messages_are_lost_more_often():
    lossy = TABLE.with_(comm={"rx_loss": 0.3, "packet_bytes": 40, "bit_rate": math.inf})
    k_of = {w: packets_for(1 + w, lossy.comm, 0, layout("sim")) for w in (1, 8)}
    assert k_of == {1: 1, 8: 3}
    got = {}
    for width in (1, 8):          # 1 packet vs 3 packets per message
        class Wide(Counter):
            def step(self, batch, w=width):
                out = super().step(batch)
                out.exports["wide"] = (tuple(np.zeros(batch.n) for _ in range(w)), np.ones(batch.n, bool))
                return out
        k = Kernel(Wide(), line(2, 0.5), platform=lossy, radius=1.0, rng=np.random.default_rng(3))
        k.run(400)
        got[width] = k.stats["receipts"] / (2 * k.stats["messages"] / 2)
    assert abs(got[1] - 0.7) < 0.07 and abs(got[8] - 0.7 ** k_of[8]) < 0.07


def test_bandwidth_bounds_messages_per_second():
    slow = TABLE.with_(comm={"packet_bytes": 32, "bit_rate": 256.0})   # one packet per second
    class Big(Counter):
        def step(self, batch):
            out = super().step(batch)
            out.exports["big"] = (tuple(np.zeros(batch.n) for _ in range(12)), np.ones(batch.n, bool))
            return out
    k = Kernel(Big(), line(2), platform=slow, radius=1.0, rng=np.random.default_rng(0))
    k.run(20)   # 2 packets per message: 2 s on air, so every other send is skipped
    assert k.stats["skipped_busy"] >= 15 and k.stats["messages"] <= 22


@pytest.mark.parametrize("backoff", [False, True])
def test_the_busy_bound_only_skips_reading_free_radios(monkeypatch, backoff):
    """A broadcast instant past every radio's busy time (``Kernel._busy_max``)
    reads no ``busy_until``: the same senders go on air, the same skips
    counted, as when every instant reads them (the bound disabled), on a
    link slow enough that every other send is skipped."""
    slow = TABLE.with_(comm={"packet_bytes": 32, "bit_rate": 256.0, "backoff": backoff})

    class Big(Counter):
        def step(self, batch):
            out = super().step(batch)
            out.exports["big"] = (tuple(np.zeros(batch.n) for _ in range(12)),
                                  np.ones(batch.n, bool))
            return out

    runs = []
    for bound in (True, False):
        if not bound:
            monkeypatch.setattr(Kernel, "_busy_after",
                                lambda self, until: setattr(self, "_busy_max", math.inf))
        k = Kernel(Big(), line(3), platform=slow, radius=1.0, rng=np.random.default_rng(0))
        k.run(30)
        runs.append((dict(k.stats), k.busy_until.copy(), k.outbox_stamp.copy()))
    assert runs[0][0] == runs[1][0] and runs[0][0]["skipped_busy"] >= 15
    for a, b in zip(runs[0][1:], runs[1][1:]):
        np.testing.assert_array_equal(a, b)


def test_backoff_intervals():
    b = Backoff(1, cap=11, enabled=True)
    sends = [bool(b.decide(np.array([0]), np.array([False]))[0]) for _ in range(60)]
    gaps = np.diff(np.flatnonzero(sends))
    assert list(gaps[:6]) == [math.ceil(1.6 ** e) for e in range(1, 7)]
    assert b.decide(np.array([0]), np.array([True]))[0] and b.b[0] == 0   # a change resets
    for _ in range(2000):
        b.decide(np.array([0]), np.array([False]))
    assert b.b[0] == 11 and b.interval(np.array([0]))[0] == math.ceil(1.6 ** 11)


@pytest.mark.parametrize("cap", [0, 3, 11, -2, 70])
def test_backoff_intervals_by_table_are_the_powers(cap):
    """The intervals looked up by exponent (``Backoff._table``; none for a
    cap too wide) are ``ceil(1.6^b)`` as numpy computes them per device,
    in ``interval`` and in ``decide``'s waits (a reference decide in step)."""
    b = Backoff(4, cap=cap, enabled=True)
    assert (b._table is None) == (abs(cap) > Backoff.TABLE)
    ref_b, ref_wait = np.zeros(4, dtype=np.int64), np.zeros(4, dtype=np.int64)
    idx = np.arange(4)
    for step in range(60):
        changed = np.array([step % 7 == 0, False, step % 13 == 5, step % 3 == 0])
        send = b.decide(idx, changed)
        rb, rw = np.where(changed, 0, ref_b), np.where(changed, 0, ref_wait)
        go = rw <= 0
        rb = np.where(go & ~changed, np.minimum(rb + 1, cap), rb)
        ref_b, ref_wait = rb, np.where(go, np.ceil(1.6 ** rb).astype(np.int64) - 1, rw - 1)
        assert np.array_equal(send, go)
        assert np.array_equal(b.b, ref_b) and np.array_equal(b.wait, ref_wait)
        assert np.array_equal(b.interval(idx), np.ceil(1.6 ** ref_b).astype(np.int64))


def test_backoff_cuts_messages_on_converged_distance():
    pos = np.random.default_rng(0).uniform(0, 4, (80, 2))
    runs = {}
    for backoff in (False, True):
        p = TABLE.with_(comm={"backoff": backoff})
        k = Kernel(Gradient(sources=(0, 1)), pos, platform=p, radius=1.0, rng=np.random.default_rng(0))
        runs[backoff] = (k.run(150), k.stats["messages"])
    (a, ma), (b, mb) = runs[False], runs[True]
    assert ma >= 5 * mb
    va, vb = a.final.value, b.final.value
    assert np.array_equal(np.isinf(va), np.isinf(vb))
    fin = np.isfinite(va)
    assert np.allclose(va[fin], vb[fin], atol=1e-6)


# ---------------------------------------------------------------- tables in the loop

def test_capacity_keeps_first_heard_in_the_kernel():
    pos = np.concatenate([[[0.0, 0.0]], np.random.default_rng(1).uniform(-0.5, 0.5, (30, 2))])
    p = TABLE.with_(neighbours={"capacity": 5, "timeout": 100.0})
    k = Kernel(Counter(), pos, platform=p, radius=2.0, rng=np.random.default_rng(0))
    k.run(3)
    first = set(k.table.senders[k.table.receiver == 0].tolist())
    k.run(8)
    assert set(k.table.senders[k.table.receiver == 0].tolist()) == first and len(first) == 5
    assert k.stats["dropped_capacity"] > 0


def test_neighbours_that_move_away_are_pruned_or_time_out():
    for prune in (True, False):
        p = TABLE.with_(neighbours={"prune_out_of_range": prune, "timeout": 5.0})
        k = Kernel(Counter(), line(2), platform=p, radius=1.0, rng=np.random.default_rng(0),
                   faults=[Displace(t=3.2, vector=(5.0, 0.0), devices=(1,))])
        k.run(5)
        assert (k.table.size == 0) == prune    # pruned at once, or still waiting for the timeout
        k.run(12)
        assert k.table.size == 0               # ... and gone after it


# ---------------------------------------------------------------- faults

def test_kill_and_add_devices():
    faults = [Kill(t=2.5, devices=(0,)), Add(t=3.5, positions=[[0.0, 0.0]])]
    k = Kernel(Gradient(sources=(0, 5)), line(6), platform=IDEAL, radius=0.6, faults=faults)
    tr = k.run(10)
    assert not tr.final.alive[0] and tr.final.alive[6]
    v = tr.final.value
    assert v[5] == 0 and np.isclose(v[4], 0.5)
    assert not any(r.fired[0] for r in tr.rounds[3:])          # the dead stay silent
    assert k.clocks.count[0] == 3 and k.clocks.count[6] > 0
    assert np.isclose(v[6], v[1] + 0.5)   # the newcomer (at 0,0) learns from device 1 only


def test_newcomers_join_with_empty_state():
    k = Kernel(Counter(), line(3), platform=SIM, radius=0.6, rng=np.random.default_rng(0),
               faults=[Add(t=4.0, positions=[[0.0, 0.2]])])
    tr = k.run(9)
    first = next(r for r in tr.rounds if r.fired[3])
    assert first.value[0][3] == 1.0 and first.value[2][3] == 0.0    # count 1, dt 0: a fresh start
    assert tr.final.value[0][3] == k.clocks.count[3] + 0 and k.round_base[3] >= 3


def test_displace_region_and_poke_and_move_source():
    env_faults = [
        Displace(t=1.5, vector=(0.0, 3.0), region=lambda p: p[:, 0] > 1.4),
        Poke(t=1.5, sensor="sense", index=1, value=1.0, devices=(3,)),
    ]
    k = Kernel(Gradient(use_sensor=True), line(5), platform=IDEAL, radius=0.6, faults=env_faults)
    tr = k.run(6)
    assert np.allclose(tr.final.positions[3:, 1], 3.0) and np.allclose(tr.final.positions[:3, 1], 0)
    assert tr.final.value[3] == 0 and np.isclose(tr.final.value[4], 0.5)
    k2 = Kernel(Gradient(use_sensor=True), line(5), platform=IDEAL, radius=0.6,
                faults=[MoveSource(t=0.5, sensor="sense", index=1, region=lambda p: p[:, 0] < 0.1)])
    k2.environment.set_region("sense", 1, lambda p: p[:, 0] > 1.9)
    tr2 = k2.run(8)
    assert tr2.rounds[0].value[4] == 0 and tr2.rounds[0].value[0] == np.inf   # source at the right
    sensed = k2.sense("sense", (np.ones(5),), np.arange(5), 8.0)
    assert list(sensed) == [1, 0, 0, 0, 0] and tr2.final.value[0] == 0      # ... then at the left


def test_absent_sensors_read_defaults():
    p = load_platform("topobo")
    k = Kernel(Counter(), line(3), platform=p, radius=1.0)
    k.environment.set("is-light", 1.0)
    assert np.all(k.sense("is-light", (), np.arange(3), 0.0) == 0)    # no light sensor
    assert np.all(k.sense("mid", (), np.arange(3), 0.0) == [0, 1, 2])
    assert all(np.all(c == 0) for c in k.sense("coord", (), np.arange(3), 0.0))


def test_mov_moves_bodies_within_speed_limit():
    from .fakes import Mover
    p = load_platform("swarmbot").with_(clock={"synchronous": True, "tick": 0.0},
                                         body={"actuation_error": 0.0})
    k = Kernel(Mover((1.0, 0.0)), line(2, 1.0), platform=p, radius=2.0, manifold=Box([0, -1], [20, 1]))
    tr = k.run(11)
    assert np.allclose(tr.final.positions[:, 0] - [0, 1], 0.08 * 11)


def test_body_sensors_on_a_robot_platform():
    from .fakes import Mover
    p = load_platform("swarmbot").with_(clock={"synchronous": True, "tick": 0.0},
                                         body={"actuation_error": 0.0})
    k = Kernel(Mover((0.0, 1.0)), line(2, 1.0), platform=p, radius=2.0,
               manifold=Box([-1, -0.1], [3, 0.1]))
    k.run(3)
    rows = np.arange(2)
    assert np.allclose(k.sense("speed", (), rows, 3.0), 0.08)
    assert np.allclose(k.sense("bearing", (), rows, 3.0), np.pi / 2)
    assert np.all(k.sense("wall-bump", (), rows, 3.0) == 1)     # driven into the wall
    assert np.all(k.sense("radius", (), rows, 3.0) == p.body.radius)
