"""A run continued in slices (``Kernel.run`` called again with more rounds)
answers what the general paths do: the recurring batch's kept count carried
over a new limit (``Clocks.set_limit``), the final record's positions and
the run's end taken without masks while every device is live."""

import numpy as np
import pytest

from proto_ref.kernel.clocks import Clocks
from proto_ref.kernel.engine import build_kernel
from proto_ref.language.loader import parse
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment
from tests.kernel.test_instants import FAULTS


def _sliced(platform, faults, record, slices=(3, 5, 8)):
    rng = np.random.default_rng(7)
    pos = rng.uniform(0, 4, (50, 2))
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
    k = build_kernel(parse("(distance-to (sense 1))"), Medium.from_points(pos, 1.0, weights="mit"),
                     environment=env, rng=np.random.default_rng(7), platform=platform,
                     faults=faults, record=record)
    out = []
    for r in slices:
        tr = k.run(r)
        last = tr.rounds[-1]
        out.append((np.asarray(last.value, dtype=float).copy(), last.t, last.fired.copy(),
                    last.positions.copy(), len(tr.rounds), k.clocks.count.copy(),
                    k.clocks._fire_at.copy(), k.clocks.last_fire.copy()))
    return out


@pytest.mark.parametrize("platform", ["ideal", "sim"])
@pytest.mark.parametrize("faults", [(), FAULTS])
@pytest.mark.parametrize("record", ["final", "all"])
def test_a_run_in_slices_is_the_run_without_kept_counts(monkeypatch, platform, faults, record):
    kept = _sliced(platform, faults, record)
    monkeypatch.setattr(Clocks, "_same_count", lambda self, rows: None)   # (the gathers)
    plain = _sliced(platform, faults, record)
    assert len(kept) == len(plain) == 3
    for a, b in zip(kept, plain):
        assert a[1] == b[1] and a[4] == b[4]
        for x, y in zip(a[:1] + a[2:4] + a[5:], b[:1] + b[2:4] + b[5:]):
            np.testing.assert_array_equal(x, y)


def test_a_new_limit_keeps_the_batch_count_with_its_least_limit():
    from proto_ref.platforms import load_platform

    clocks = Clocks(10, load_platform("ideal").clock, np.random.default_rng(0))
    clocks.start(np.arange(10), 0.0)
    clocks.set_limit(None, 50)
    rows = clocks.due_fire(clocks.next_instant())
    clocks.fire(rows, 0.0)
    assert clocks._same_count(rows) == (1, 0.0, 50)
    clocks.set_limit(None, 60)
    assert clocks._same_count(rows) == (1, 0.0, 60)
    clocks.set_limit(np.array([4]), 1)   # (row 4 at its limit now)
    assert clocks._same_count(rows) == (1, 0.0, 1)
    dt, first = clocks.fire(rows, 1.0)
    assert not clocks.below_limit(rows) and np.isinf(clocks._fire_at[4])
    assert np.isfinite(np.delete(clocks._fire_at, 4)).all()


@pytest.mark.parametrize("agenda", [True, False])
def test_the_recurring_batch_stamped_in_one_pass_is_numpys(monkeypatch, agenda):
    """Synchronous clocks firing the whole swarm: the compiled one-pass stamp
    of the counts and broadcasts (``stamp_span``) and the kept read-only dt
    and first give what numpy's writes and fresh arrays give, through
    limits, stops and starts."""
    from proto_ref.kernel import clocks as C, compiled
    from proto_ref.platforms import load_platform
    from tests.kernel.test_round_costs import _drive, _same

    if not compiled.HAVE_NUMBA:
        pytest.skip("numba not installed")
    spec = load_platform("ideal").clock   # (synchronous: the batch recurs)
    # (the batch recurring first; then stops, starts and limits, after which
    # the counts differ and numpy's path answers)
    rng = np.random.default_rng(2)
    ops = np.concatenate([np.zeros(30, dtype=int), rng.choice([0, 0, 1, 2, 3], 60)])
    calls = []
    inner, cycle = C.stamp_span, C.cycle_span

    def counted(*args):
        calls.append(args[3] - args[2])
        return inner(*args)

    def cycled(*args):   # (the synchronous cycle's pass: the stamp and the times)
        calls.append(args[6] - args[5])
        return cycle(*args)

    def run(comp: bool):
        with monkeypatch.context() as m:
            m.setattr(C, "stamp_span", counted)
            m.setattr(C, "cycle_span", cycled)
            if agenda:   # (the same rows array each round)
                m.setattr(C.Clocks, "AGENDA_MIN_SYNC", 0)
            clocks = C.Clocks(30, spec, np.random.default_rng(1))
            clocks.compiled = comp
            clocks.start(np.arange(30), 0.0)
            clocks.set_limit(None, 40)
            return _drive(clocks, np.random.default_rng(1), len(ops), ops)

    plain = run(False)
    assert not calls
    _same(run(True), plain)
    if agenda:   # (the agenda hands out the same rows: the batch recurs, stamped)
        assert len(calls) > 10
