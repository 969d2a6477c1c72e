"""The kernel's per-round shortcuts answer what the full computation does.

Each is checked against the computation it skips, under the changes that
must invalidate it: clocks starting and stopping (faults: a kill, a new
device), limits changing (a second run), batches other than the recurring
one firing, slots changing shape or validity.
"""

import numpy as np
import pytest

from proto_ref.kernel import clocks as C
from proto_ref.kernel.store import SlotStore
from proto_ref.platforms import load_platform

from .fakes import next_due


def _drive(clocks, rng, steps, ops):
    """A seeded sequence of instants on ``clocks``: at each, the due sends
    are sent and the due devices fire — whole, or split so that other arrays
    fire too — with clocks started, stopped and limited in between. Returns
    everything the clocks answered."""
    seen = []
    n = len(clocks.count)
    for step in range(steps):
        t = clocks.next_instant()
        if not np.isfinite(t):
            break
        op = ops[step]
        if op == 1:
            clocks.stop(rng.choice(n, 3, replace=False))
        elif op == 2:
            clocks.start(rng.choice(n, 4, replace=False), t)
        elif op == 3:
            clocks.set_limit(rng.choice(n, 5, replace=False), int(rng.integers(2, 9)))
        due = next_due(clocks)
        if due is None:
            break
        t, send, fire = due
        out = []
        if len(fire):
            parts = [fire] if op != 4 else [fire[: len(fire) // 2], fire[len(fire) // 2:]]
            for part in parts:
                dt, first = clocks.fire(part, t)
                out.append((dt.copy(), first.copy()))
        seen.append((t, send.copy(), fire.copy(), out, clocks.count.copy(),
                     clocks._fire_at.copy(), clocks._send_at.copy(),
                     clocks.last_fire.copy()))
    return seen


def _python_twins(m):
    """The clocks' compiled loops (fire, the due scan, the calendar) replaced
    by their plain-Python twins."""
    from proto_ref.kernel import calendar

    m.setattr(C, "fire_rows", C.fire_rows_py)
    m.setattr(C, "scan_due", C.scan_due_py)
    for name, twin in (("span", "span_py"), ("fill", "fill_py"), ("next_due", "next_py"),
                       ("clear", "clear_py"), ("clear_slot", "clear_slot_py"),
                       ("rows", "rows_py")):
        m.setattr(calendar, name, getattr(calendar, twin))

    def no_numba(fn):
        raise AssertionError(f"{fn.__name__} compiled where its twin should run")
    m.setattr(calendar, "compile_loop", no_numba)


def _same(a, b):
    assert len(a) == len(b) > 10
    for x, y in zip(a, b):
        assert x[0] == y[0]
        for u, v in zip(x[1:3] + x[4:], y[1:3] + y[4:]):
            np.testing.assert_array_equal(u, v)
        assert len(x[3]) == len(y[3])
        for (d1, f1), (d2, f2) in zip(x[3], y[3]):
            np.testing.assert_array_equal(d1, d2)
            np.testing.assert_array_equal(f1, f2)


@pytest.mark.parametrize("platform", ["ideal", "sim", "swarmbot"])
@pytest.mark.parametrize("seed", [0, 1])
def test_the_agenda_and_the_kept_counts_are_the_scan(monkeypatch, platform, seed):
    """The agenda (instants kept checked while no row due there moves) and the
    kept count of a recurring synchronous batch give, instant by instant,
    what a scan of every device and the per-device gathers give."""
    spec = load_platform(platform).clock
    n = 40
    ops = np.random.default_rng(seed + 10).choice([0, 0, 0, 1, 2, 3, 4], 400)

    def run(agenda: bool):
        with monkeypatch.context() as m:
            m.setattr(C.Clocks, "AGENDA_MIN", 0 if agenda else 1 << 40)
            m.setattr(C.Clocks, "AGENDA_MIN_SYNC", 0 if agenda else 1 << 40)
            m.setattr(C.Clocks, "AGENDA_MIN_VARIED", 0 if agenda else 1 << 40)
            if not agenda:
                m.setattr(C.Clocks, "_same_count", lambda self, rows: None)
            clocks = C.Clocks(n, spec, np.random.default_rng(seed))
            clocks.start(np.arange(n - 6), 0.0)
            clocks.set_limit(None, 30)
            return _drive(clocks, np.random.default_rng(seed), len(ops), ops)

    _same(run(True), run(False))


@pytest.mark.parametrize("platform", ["swarmbot", "mica2"])
@pytest.mark.parametrize("loop", ["python", "numba"])
def test_the_compiled_fire_is_the_numpy_fire(monkeypatch, platform, loop):
    """``Clocks.fire`` by the compiled loop (free-running clocks of unequal
    periods, as under numba's backend) answers, instant by instant, what
    the numpy path does, with clocks limited (some past their limit),
    stopped and started in between; the loop ran (as Python where numba is
    not installed)."""
    from proto_ref.kernel import compiled

    if loop == "numba" and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    spec = load_platform(platform).clock
    n = 40
    # (limits and split batches first; then stops and starts, after which
    # not every clock runs and the numpy path answers)
    rng = np.random.default_rng(3)
    ops = np.concatenate([rng.choice([0, 0, 0, 3, 4], 150), rng.choice([0, 0, 3, 4, 1, 2], 150)])
    inner = C.fire_rows_py if loop == "python" else C.fire_rows
    calls = []

    def counted(*args):
        calls.append(len(args[0]))
        return inner(*args)

    def run(comp: bool):
        with monkeypatch.context() as m:
            if loop == "python":   # (the compiled clocks' due scan and calendar too, as Python)
                _python_twins(m)
            m.setattr(C, "fire_rows", counted)
            clocks = C.Clocks(n, spec, np.random.default_rng(4))
            clocks.compiled = comp
            clocks.start(np.arange(n), 0.0)
            clocks.set_limit(None, 25)
            return _drive(clocks, np.random.default_rng(4), len(ops), ops)

    plain = run(False)
    assert not calls
    _same(run(True), plain)
    assert len(calls) > 20


def test_a_kept_count_is_dropped_when_a_clock_changes():
    """A synchronous batch's kept count is used while nothing but its own
    firing changed the clocks, and not after a start, a stop or a limit."""
    spec = load_platform("ideal").clock
    clocks = C.Clocks(10, spec, np.random.default_rng(0))
    clocks.start(np.arange(8), 0.0)
    clocks.set_limit(None, 50)
    rows = clocks.due_fire(clocks.next_instant())
    clocks.fire(rows, 0.0)
    assert clocks._same_count(rows) == (1, 0.0, 50)
    assert clocks.below_limit(rows)
    assert clocks._same_count(rows.copy()) is None   # found by identity only
    # (a start or a stop leaves every clock below its limit: the rows are
    # still known below theirs; a limit a clock has reached is not, and a
    # limit keeps the count, its least limit read anew: test_run_slices.py)
    for change, below in ((lambda: clocks.start(np.array([8]), 1.0), True),
                          (lambda: clocks.stop(np.array([3])), True)):
        clocks.fire(rows, 1.0)
        assert clocks._same_count(rows) is not None
        change()
        assert clocks._same_count(rows) is None and clocks.below_limit(rows) == below


def test_below_limit_is_false_at_the_last_round():
    spec = load_platform("ideal").clock
    clocks = C.Clocks(4, spec, np.random.default_rng(0))
    clocks.start(np.arange(4), 0.0)
    clocks.set_limit(None, 2)
    rows = clocks.due_fire(0.0)
    clocks.fire(rows, 0.0)
    assert clocks.below_limit(rows)
    clocks.fire(rows, 1.0)
    assert not clocks.below_limit(rows)
    assert np.isinf(clocks._fire_at).all()


def test_write_all_is_one_write_per_slot():
    """Writing an execution's exports at once (the rows' span found once, a
    shared mask asked once) stores what writing them one by one does."""
    rng = np.random.default_rng(3)
    n = 12
    for rows in (np.arange(n), np.array([1, 4, 5, 9]), np.arange(3, 8)):
        m = len(rows)
        shared = rng.random(m) < 0.6
        items = [("a", (rng.random(m), shared)), ("b", ((rng.random(m), rng.random(m)), shared)),
                 ("c", (rng.random(m), np.ones(m, dtype=bool))), ("d", ((), shared)),
                 ("e", (rng.random(m), None)), ("f", (rng.random(m), True))]
        one, each = SlotStore(n), SlotStore(n)
        for store in (one, each):   # earlier values the invalid rows keep
            store.write("a", np.arange(n), np.full(n, 7.0))
        one.write_all(rows, items)
        for key, (v, mask) in items:
            each.write(key, rows, v, mask)
        assert list(one.blocks) == list(each.blocks) and one.shapes == each.shapes
        for key in one.blocks:
            assert np.array_equal(one.blocks[key], each.blocks[key])
            assert np.array_equal(one.valid[key], each.valid[key])
        out = SlotStore(n)
        out.copy_keys(one, rows)
        ref = SlotStore(n)
        for key in one.keys():
            ref.copy_rows(one, key, rows)
        for key in one.blocks:
            assert np.array_equal(out.blocks[key], ref.blocks[key])
            assert np.array_equal(out.valid[key], ref.valid[key])


def test_final_records_skip_by_the_clocks_limit(monkeypatch):
    """record = "final" skips the rounds before the last by the clocks'
    limit; the run (kills, additions, a second run) is the one that counts
    every batch's rounds."""
    from tests.kernel.test_instants import FAULTS, _run, _same as same_run

    for platform in ("ideal", "sim"):
        kept = _run(platform, faults=FAULTS, record="final")
        with monkeypatch.context() as m:
            m.setattr(C.Clocks, "below_limit", lambda self, rows: False)
            counted = _run(platform, faults=FAULTS, record="final")
        same_run(kept, counted)


def test_round_base_added_only_once_a_newcomer_has_one(monkeypatch):
    """The newcomers' round base is left out of the counts while every device
    has base 0; with additions (bases above 0) the run is the one that always
    adds it."""
    from proto_ref.kernel.kernel import Kernel
    from tests.kernel.test_instants import FAULTS, _run, _same as same_run

    for record in ("all", "final"):
        kept = _run("sim", faults=FAULTS, record=record)
        with monkeypatch.context() as m:
            init = Kernel.__init__

            def always(self, *a, **kw):
                init(self, *a, **kw)
                self.based = True
            m.setattr(Kernel, "__init__", always)
            added = _run("sim", faults=FAULTS, record=record)
        same_run(kept, added)


def test_final_records_of_a_blocked_batch(monkeypatch):
    """A batch run in blocks skips its blocks' records by the batch's limit:
    the same final round as counting each block."""
    from proto_ref.kernel import topology
    from tests.kernel.test_instants import _run, _same as same_run

    monkeypatch.setattr(topology.block_bounds, "__defaults__", (60,))   # many blocks
    kept = _run("ideal", faults=(), record="final", rounds=5)
    monkeypatch.setattr(C.Clocks, "below_limit", lambda self, rows: False)
    counted = _run("ideal", faults=(), record="final", rounds=5)
    assert len(kept[0]) == 1   # the last round, recorded
    same_run(kept, counted)


@pytest.mark.parametrize("platform", ["sim", "swarmbot", "mica2"])
@pytest.mark.parametrize("comp", [False, "python", "numba"])
def test_the_remembered_least_instants_answer_the_scan(monkeypatch, platform, comp):
    """Without an agenda, an instant at which the least execution (or
    broadcast) found by ``next_instant`` lies later answers no row due
    without a scan, while nothing moved since: the same rows, instant by
    instant, as a scan of every device, with clocks stopped, started,
    limited and fired in parts in between; the shortcut was taken. With
    the compiled loops (fire, and the one pass finding the least instants
    and the rows at them; as Python or by numba) the same."""
    from proto_ref.kernel import compiled

    if comp == "numba" and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    spec = load_platform(platform).clock
    n = 40
    ops = np.random.default_rng(7).choice([0, 0, 0, 1, 2, 3, 4], 300)
    skipped = []

    def run(remember: bool):
        with monkeypatch.context() as m:
            m.setattr(C.Clocks, "AGENDA_MIN", 1 << 40)
            m.setattr(C.Clocks, "AGENDA_MIN_VARIED", 1 << 40)
            if not remember:
                m.setattr(C.Clocks, "due_fire", lambda self, t: (self._fire_at <= t).nonzero()[0])
                m.setattr(C.Clocks, "due_send", lambda self, t: (self._send_at <= t).nonzero()[0])
            else:
                for name in ("due_fire", "due_send"):
                    inner = getattr(C.Clocks, name)

                    def counted(self, t, inner=inner):
                        got = inner(self, t)
                        skipped.append(got is C._NONE)
                        return got
                    m.setattr(C.Clocks, name, counted)
            if comp == "python":   # (the compiled loops' Python twins)
                _python_twins(m)
            clocks = C.Clocks(n, spec, np.random.default_rng(5))
            clocks.compiled = bool(comp)
            clocks.start(np.arange(n - 6), 0.0)
            clocks.set_limit(None, 30)
            return _drive(clocks, np.random.default_rng(5), len(ops), ops)

    _same(run(True), run(False))
    assert sum(skipped) > 20


def test_the_compiled_scan_is_numpys():
    """``scan_due`` (as Python) answers numpy's least of each array and the
    rows at it, with infinities, ties, -inf, and NaN flagged."""
    rng = np.random.default_rng(0)
    for case in range(60):
        n = int(rng.integers(0, 30))
        f = rng.choice([0.5, 0.7, 1.1, np.inf, -np.inf], n) if case % 3 else np.full(n, np.inf)
        s = rng.choice([0.3, 0.7, np.inf], n)
        if case % 7 == 6 and n:
            s[int(rng.integers(n))] = np.nan
        rows = np.empty((2, n), dtype=np.int64)
        fm, sm, nf, ns, nan = C.scan_due_py(f, s, rows)
        assert nan == bool(np.isnan(s).any())
        if nan:
            continue
        for least, got, k, a in ((fm, rows[0], nf, f), (sm, rows[1], ns, s)):
            assert least == (np.min(a) if n else np.inf)
            want = (a <= least).nonzero()[0] if least < np.inf else np.zeros(0, int)
            np.testing.assert_array_equal(got[:k], want)


@pytest.mark.parametrize("loop", ["python", "numba", "numba-by-key"])
def test_the_compiled_copy_of_the_exports_is_copy_keys(monkeypatch, loop):
    """``copy_keys`` of scattered rows by one loop over every key (as under
    numba's backend; or one loop a key, where the blocks are not of one
    type) leaves every block and validity bit for bit as the numpy copy
    does: scalars, tuples and presence slots, partly valid (invalid rows'
    old values kept), a key whose shape changes, NaN payloads and -0.0."""
    from proto_ref.kernel import compiled, store as S

    if loop != "python" and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    if loop == "python":
        monkeypatch.setattr(S, "copy_valid_rows", S.copy_valid_rows_py)
        monkeypatch.setattr(S, "copy_valid_keys", S.copy_valid_keys_py)
    if loop == "numba-by-key":
        monkeypatch.setattr(S, "copy_valid_keys", None)   # (never called)
        monkeypatch.setattr(S, "_plain", lambda a, dtype, ndim: False)
    n = 50
    stores = {}
    for comp in (False, True):
        src, dst = SlotStore(n), SlotStore(n)
        dst.compiled = comp
        r = np.random.default_rng(9)
        for step in range(12):
            rows = np.arange(n)
            a = r.normal(size=n)
            a[:4] = [np.nan, -0.0, np.inf, np.frombuffer(b"\x01\x00\x00\x00\x00\x00\xf8\x7f")[0]]
            values = {"a": a if step % 4 != 3 else (a, r.normal(size=n)),   # (a change of shape)
                      "b": (r.normal(size=n), (r.normal(size=n),) * 2), "p": ()}
            for key, v in values.items():
                src.write(key, rows, v, r.random(n) < 0.7)
            tx = np.sort(r.choice(n, int(r.integers(1, 20)), replace=False)).astype(np.int64)
            dst.copy_keys(src, tx)
        stores[comp] = dst
    a, b = stores[False], stores[True]
    assert a.shapes == b.shapes and set(a.blocks) == set(b.blocks) == {"a", "b", "p"}
    for key in a.blocks:
        assert S.same_bits(a.blocks[key], b.blocks[key])
        np.testing.assert_array_equal(a.valid[key], b.valid[key])


@pytest.mark.parametrize("platform", ["sim", "swarmbot"])
def test_a_sent_broadcast_stays_sent_through_a_refresh(monkeypatch, platform):
    """``sent`` leaves the true broadcast time in place (only its snapped
    time says none is pending): instant by instant, with clocks stopped,
    started and limited (each a refresh) after broadcasts, the clocks
    answer what they did when ``sent`` cleared the true time too."""
    spec = load_platform(platform).clock
    n = 40
    ops = np.random.default_rng(11).choice([0, 0, 1, 2, 3, 3], 300)
    sent = C.Clocks.sent

    def run(clear: bool):
        with monkeypatch.context() as m:
            m.setattr(C.Clocks, "AGENDA_MIN", 1 << 40)
            m.setattr(C.Clocks, "AGENDA_MIN_VARIED", 1 << 40)
            if clear:
                def cleared(self, idx):
                    sent(self, idx)
                    self.send_at[idx] = np.inf
                m.setattr(C.Clocks, "sent", cleared)
            clocks = C.Clocks(n, spec, np.random.default_rng(6))
            clocks.start(np.arange(n - 6), 0.0)
            clocks.set_limit(None, 30)
            return _drive(clocks, np.random.default_rng(6), len(ops), ops)

    _same(run(False), run(True))


@pytest.mark.parametrize("loop", ["python", "numba"])
@pytest.mark.parametrize("platform", ["swarmbot", "mica2"])
def test_the_calendar_answers_the_scan(monkeypatch, loop, platform):
    """The compiled clocks' calendar (calendar.py: the devices due at each
    tick, kept by the fire loop and ``sent``) answers, instant by instant,
    what the numpy scan does, with clocks stopped, started (it is dropped
    and filled again), limited and fired in parts; it answered most
    instants, and emptied a whole slot at most broadcasts. As Python, or
    by numba."""
    from proto_ref.kernel import calendar, compiled

    if loop == "numba" and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    spec = load_platform(platform).clock
    n = 150   # (three words of bits)
    ops = np.random.default_rng(8).choice([0] * 12 + [1, 2, 3, 4, 4], 300)
    answered = []

    def run(comp: bool):
        with monkeypatch.context() as m:
            m.setattr(C.Clocks, "CAL_WAIT", 0)   # (filled again at once after a drop)
            if loop == "python":
                _python_twins(m)
            inner, whole = calendar.next_due, calendar.clear_slot

            def counted(*args):
                answered.append(1)
                return inner(*args)

            def emptied(*args):
                answered.append(0)
                return whole(*args)
            m.setattr(calendar, "next_due", counted)
            m.setattr(calendar, "clear_slot", emptied)
            clocks = C.Clocks(n, spec, np.random.default_rng(9))
            clocks.compiled = comp
            clocks.start(np.arange(n - 10), 0.0)
            clocks.set_limit(None, 40)
            return _drive(clocks, np.random.default_rng(9), len(ops), ops)

    plain = run(False)
    assert not answered
    _same(run(True), plain)
    assert sum(answered) > 200 and answered.count(0) > 100


def test_the_calendar_loops_answer_numpy():
    """The calendar's loops (as Python): filled from snapped times, the rows at
    the least tick of each kind are ``flatnonzero`` of the times there,
    ascending, across words; cleared rows leave it; a NaN, a non-positive
    time or one off the tick grid is refused."""
    from proto_ref.kernel import calendar as K

    rng = np.random.default_rng(1)
    tick = 0.1
    for case in range(40):
        n = int(rng.integers(1, 200))
        f = np.ceil(rng.uniform(3.05, 4.2, n) / tick - 1e-9) * tick
        s = np.ceil(rng.uniform(3.05, 3.6, n) / tick - 1e-9) * tick
        f[rng.random(n) < 0.2] = np.inf
        s[rng.random(n) < 0.3] = np.inf
        lo, hi, ok = K.span_py(f, s, tick)
        assert ok
        fin = np.concatenate([f[np.isfinite(f)], s[np.isfinite(s)]])
        if not fin.size:
            continue
        assert lo == round(fin.min() / tick) and hi == round(fin.max() / tick)
        bits = np.empty((2, 32, (n + 63) >> 6), dtype=np.uint64)
        count = np.empty((2, 32), dtype=np.int64)
        K.fill_py(f, s, tick, bits, count)
        rows = np.empty((2, n), dtype=np.int64)
        for step in range(3):
            fm, sm, nf, ns, kf, ks = K.next_py(bits, count, lo, f, s)
            for a, k in ((0, kf), (1, ks)):
                assert K.rows_py(bits, a, k & 31, rows[a]) == (nf, ns)[a] if k >= 0 else True
            want = C.scan_due_py(f, s, np.empty((2, n), dtype=np.int64))
            assert (fm, sm, nf, ns) == want[:4]
            for a, least, k, tk in ((f, fm, nf, kf), (s, sm, ns, ks)):
                np.testing.assert_array_equal(rows[int(a is s), :k],
                                              (a == least).nonzero()[0] if k else [])
                assert tk == (round(least / tick) if k else -1)
            if kf >= 0 or ks >= 0:
                lo = min(k for k in (kf, ks) if k >= 0)
            # the least broadcasts go out (their slot at once, or one by one),
            # half the least executions stop
            if step % 2 and ns:
                K.clear_slot_py(s, rows[1, :ns].copy(), bits, count, 1, ks & 31)
            else:
                assert K.clear_py(s, rows[1, :ns].copy(), tick, lo, bits, count, 1)
            assert K.clear_py(f, rows[0, :nf:2].copy(), tick, lo, bits, count, 0)
            ticks = np.round(s[np.isfinite(s)] / tick).astype(np.int64) % 32
            assert (count[1] == np.bincount(ticks, minlength=32)).all()
    for bad in (np.nan, 0.0, -0.3, 0.15):
        assert not K.span_py(np.array([0.3, bad]), np.array([np.inf, 0.5]), tick)[2]
    assert not K.clear_py(np.array([9.0]), np.array([0]), tick, 1, bits, count, 0)


@pytest.mark.parametrize("backend", ["fused", "numba"])
@pytest.mark.parametrize("platform", ["swarmbot", "ideal"])
def test_the_slowest_round_tallied_by_the_clocks_is_a_recount(monkeypatch, backend, platform):
    """The slowest live device's round (``Kernel._rounds_done``), moved on by
    the hits the clocks tally as they fire (``Clocks.watch``) or by a
    gather, is at every instant the least count a recount of every live
    device gives, with and without kills, a move and newcomers (round
    bases); the compiled clocks tallied."""
    from proto_ref.kernel import compiled
    from proto_ref.kernel.kernel import Kernel

    from .media import faulted_swarm

    if backend == "numba" and not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    inner, tallied, checked = Kernel._rounds_done, C.Clocks._tallied, []

    def checked_done(self, rounds):
        got = inner(self, rounds)
        live = self.alive
        if live.any():
            assert got == int((self.clocks.count + self.round_base)[live].min())
            checked.append(got)
        return got

    def counted(self, rows, hits):
        checked.append(-1)
        return tallied(self, rows, hits)
    monkeypatch.setattr(Kernel, "_rounds_done", checked_done)
    monkeypatch.setattr(C.Clocks, "_tallied", counted)
    for faults in (True, False):
        checked.clear()
        faulted_swarm(platform, backend, 9, faults=faults)
        tallies = checked.count(-1)
        assert len(checked) - tallies > 8
        if platform == "swarmbot" and backend == "numba" and not faults:
            # (by the compiled fire only: every slot's clock running, so no
            # newcomer to come; a synchronous swarm fires whole)
            assert tallies > 40
        else:
            assert not tallies


@pytest.mark.parametrize("platform", ["swarmbot", "sim"])
@pytest.mark.parametrize("faults", [True, False])
def test_a_young_group_holds_none_of_the_rows_due(monkeypatch, platform, faults):
    """Where the group's first execution is less than ``Clocks.apart`` before
    an instant, ``Kernel._in_group`` answers that none of the rows due then
    executed in it without looking them up: the group's own answer
    (``Group.has_any``) is False at every such instant, through kills, a
    move and newcomers; the lookup was skipped at many instants and taken
    at some."""
    from proto_ref.kernel.kernel import Kernel

    from .media import faulted_swarm

    inner, seen = Kernel._in_group, []

    def checked(self, rows, t, sending):
        got = inner(self, rows, t, sending)
        g = self.group
        young = bool(g.segments) and t - g.segments[0].t < self.clocks.apart(t)[sending]
        assert got == g.has_any(rows)
        seen.append(young)
        return got
    monkeypatch.setattr(Kernel, "_in_group", checked)
    faulted_swarm(platform, "fused", 12, faults=faults)
    assert sum(seen) > 30 and len(seen) - sum(seen) > 5


def test_the_slowest_count_in_one_pass_is_numpys():
    """``slowest`` (as Python): the least count of the live devices (plus the
    round bases where they are added), how many are at it and how many are
    live, as numpy's recount gives; none live: no device counted."""
    rng = np.random.default_rng(2)
    for case in range(30):
        n = int(rng.integers(1, 60))
        count = rng.integers(0, 5, n)
        base = rng.integers(0, 3, n) if case % 2 else np.zeros(n, dtype=np.int64)
        live = rng.random(n) < (0.0 if case % 7 == 3 else 0.7)
        least, at, m = C.slowest_py(count, base, live, bool(case % 2))
        c = (count + base)[live]
        assert m == c.shape[0]
        if m:
            assert (least, at) == (c.min(), np.count_nonzero(c == c.min()))


def test_the_lowest_bit_compiled_is_the_halving():
    """The compiled ``_low_bit`` (the processor's count of trailing zeros)
    answers the plain halving at every bit, alone and with higher bits."""
    from proto_ref.kernel import calendar as K, compiled

    if not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    low = K._trailing_zeros()
    for b in range(64):
        for above in (0, (1 << 63) if b < 63 else 0, 0x5555555555555555 << b & (2**64 - 1)):
            x = np.uint64((1 << b) | above)
            assert low(x) == K._low_bit(x) == b
