"""A synchronous swarm's steady round replayed from what the last one kept
changes no result: each fast path is switched off and the run compared
with it on, on a case that takes it every round and on cases that leave
it (a stop, a limit reached, a newcomer, faults)."""

import numpy as np
import pytest

from proto_ref.kernel.clocks import Clocks
from proto_ref.kernel.engine import build_kernel
from proto_ref.kernel.faults import Add, Displace, Kill, Poke
from proto_ref.language.loader import parse
from proto_ref.platforms.platform import load_platform
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment

from .fakes import next_due


def _clock_log(cycle: bool, n=12, rounds=9, events=(), compiled=False):
    """Every answer and every array of synchronous clocks driven as the
    kernel drives them, ``events`` ({instant index: action}) in between."""
    c = Clocks(n, load_platform("ideal").clock, np.random.default_rng(0))
    c.CYCLE = cycle
    c.compiled = compiled   # (the cycle's writes by one compiled pass over a span)
    c.start(np.arange(n - 2), 0.0)    # (two slots idle until started)
    c.set_limit(None, rounds)
    log, entered = [], 0
    for i in range(4 * rounds):
        if i in events:
            events[i](c)
        due = next_due(c)
        if due is None:
            break
        t, send, fire = due
        got = c.fire(fire, t) if len(fire) else None
        entered += c._cyc is not None
        # (arrays by their bytes: NaN equal to NaN, -0.0 not to 0.0)
        log.append((t, send.tolist(), fire.tolist(),
                    None if got is None else (got[0].tobytes(), got[1].tobytes()),
                    c._fire_at.tobytes(), c._send_at.tobytes(), c.count.tobytes(),
                    c.last_fire.tobytes(), c.send_at.tobytes(), c.below_limit(fire)))
    return log, entered


@pytest.mark.parametrize("events", [
    {},                                                       # every round in the cycle
    {7: lambda c: c.stop(np.array([3]))},                     # a stop leaves it
    {9: lambda c: c.start(np.array([10, 11]), c.last_fire[0])},   # newcomers join
    {5: lambda c: c.set_limit(np.array([2]), 3)},             # a limit reached early
], ids=["steady", "stop", "start", "limit"])
@pytest.mark.parametrize("compiled", [False, True], ids=["numpy", "compiled"])
def test_the_clocks_cycle_is_the_agendas(events, compiled):
    if compiled:
        pytest.importorskip("numba", exc_type=ImportError)   # (a blocked or broken install: skipped)
    on, entered = _clock_log(True, events=events, compiled=compiled)
    off, never = _clock_log(False, events=events)
    assert entered > 0 and never == 0   # (the cycle was taken, and only where allowed)
    assert on == off


def _crf_run(platform, faults=(), rounds=8, n=40, backend=None,
             program="(distance-to (sense 1))"):
    rng = np.random.default_rng(3)
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
    k = build_kernel(parse(program),
                     Medium.from_points(rng.uniform(0, 4, (n, 2)), 1.0, weights="mit"),
                     environment=env, rng=np.random.default_rng(3), platform=platform,
                     faults=faults, record="all", backend=backend)
    tr = k.run(rounds)
    return ([np.asarray(r.value, dtype=float).tobytes() for r in tr.rounds],
            [r.t for r in tr.rounds], [r.fired.tolist() for r in tr.rounds], dict(k.stats))


@pytest.mark.parametrize("faults", [
    (),
    (Kill(2.25, devices=(7, 3)), Add(4.15, positions=np.array([[1.0, 1.0]])),
     Poke(3.65, sensor="sense", value=1.0, devices=(10, 11), index=1)),
], ids=["steady", "faults"])
def test_a_kernel_run_with_the_clocks_cycle_is_without_it(monkeypatch, faults):
    on = _crf_run("ideal", faults)
    monkeypatch.setattr(Clocks, "CYCLE", False)
    off = _crf_run("ideal", faults)
    assert on == off


def _store_log(general: bool, monkeypatch):
    """Writes and copies of a whole swarm's span, as a round makes them, and
    ones that leave the kept views (a mask, a new shape, a new key, a row
    made invalid in place); every block, validity and shape after each."""
    from proto_ref.kernel import store as S

    if general:   # (no span found: every write and copy by the rows' gathers)
        monkeypatch.setattr(S, "spans", lambda rows: None)
    n = 9
    rows = np.arange(n)
    pending, outbox = S.SlotStore(n), S.SlotStore(n)
    rng = np.random.default_rng(1)
    ones = np.ones(n, dtype=bool)
    half = rng.uniform(size=n) < 0.5
    log = []

    def snap():
        for st in (pending, outbox):
            log.append(sorted((k, st.shapes[k], st.blocks[k].tobytes(), st.valid[k].tobytes())
                              for k in st.blocks))
            for k in sorted(st.blocks):   # (and read back: fresh, writable arrays)
                value, ok = st.read(k, rows)
                cols = value if isinstance(value, tuple) else (value,)
                assert all(c.flags.writeable and c.flags.owndata for c in cols + (ok,))
                log.append((k, [c.tobytes() for c in cols], ok.tobytes()))

    def write(items):
        pending.write_all(rows, items)
        snap()
        outbox.copy_keys(pending, rows)
        snap()

    for _ in range(2):   # (the second round through the kept views and plan)
        write([(0, (rng.normal(size=n), ones)), (1, ((), ones)),
               (2, ((rng.normal(size=n), rng.normal(size=n)), None))])
    pending.write_all(rows, [(0, (rng.normal(size=n), ones))])      # (not copied: the invalid
    write([(0, (rng.normal(size=n), half)), (1, ((), half))])       # rows' values stay behind)
    write([(0, ((rng.normal(size=n), -np.zeros(n)), ones))])        # a new shape
    write([(3, (np.float64(2.5), ones)), (1, ((), ones))])         # a new key, a 0-d value
    write([(1, ((), ones)), (0, (rng.normal(size=n), ones)),          # a shape changed among
           (2, ((rng.normal(size=n), rng.normal(size=n)), ones))])   # kept views, one call
    pending.valid[2][4] = False   # (as DeviceBatch.drop_state writes it)
    write([(0, ((rng.normal(size=n), np.full(n, np.nan)), ones))])
    return log


def test_the_stores_kept_views_are_the_general_writes(monkeypatch):
    kept = _store_log(False, monkeypatch)
    general = _store_log(True, monkeypatch)
    assert kept == general


def _noisy_ideal():
    """``ideal`` with a ranging error: vectors drawn afresh every batch."""
    import dataclasses

    p = load_platform("ideal")
    return dataclasses.replace(p, localisation=dataclasses.replace(p.localisation,
                                                                   range_error=0.05))


@pytest.mark.parametrize("case", [
    ("ideal", (), "(distance-to (sense 1))"),
    ("ideal", (Kill(2.25, devices=(7, 3)), Displace(3.45, vector=(0.3, 0.0), devices=(5, 6)),
               Add(4.15, positions=np.array([[1.0, 1.0]]))), "(distance-to (sense 1))"),
    ("ideal", (), "(mov (disperse))"),                 # moving: links queried per batch
    ("noisy", (), "(tup (distance-to (sense 1)) (sum-hood (nbr-range)))"),
    ("mit2010", (), "(distance-to (sense 1))"),
], ids=["steady", "faults", "motion", "noisy", "mit2010"])
def test_a_kept_board_structure_is_the_one_looked_up(monkeypatch, case):
    from proto_ref.kernel.kernel import Kernel

    platform, faults, program = case
    platform = _noisy_ideal() if platform == "noisy" else platform
    on = _crf_run(platform, faults, program=program)
    monkeypatch.setattr(Kernel, "HOOD_PLAN", False)
    off = _crf_run(platform, faults, program=program)
    assert on == off
