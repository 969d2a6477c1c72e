"""A small swarm's steady round without its per-round checks: each kept
answer (numpy's error state, a lent board's checks, a store's column view,
the executor's store read and written straight) gives what the general
path gives, and is dropped where what it kept changed."""

import warnings
from types import SimpleNamespace

import numpy as np
import pytest

from proto_ref import runtime
from proto_ref.kernel import engine
from proto_ref.kernel.engine import build_kernel
from proto_ref.kernel.faults import Add, Kill, Poke
from proto_ref.kernel.kernel import Kernel, _BoardReader
from proto_ref.kernel.store import SlotStore
from proto_ref.language.loader import parse
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment
from proto_ref.vm.backends import have_numba


def test_quiet_is_errstate_and_restores_the_state():
    before = np.geterr()
    token = runtime.quiet_on()
    assert np.geterr() == {k: "ignore" for k in before}
    inner = runtime.quiet_on()
    assert inner is None   # (already ignoring: nothing set)
    runtime.quiet_off(inner)
    assert np.geterr() == {k: "ignore" for k in before}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        np.array([1.0]) / 0.0   # (no warning raised)
    runtime.quiet_off(token)
    assert np.geterr() == before
    # under another state (raise on divide), the ignoring one is made anew
    with np.errstate(divide="raise"):
        token = runtime.quiet_on()
        assert token is not None and np.geterr()["divide"] == "ignore"
        runtime.quiet_off(token)
        with pytest.raises(FloatingPointError):
            np.array([1.0]) / 0.0


def test_quiet_without_numpys_context_variable_is_errstate(monkeypatch):
    # (a numpy whose private context variable moved: the public errstate)
    monkeypatch.setattr(runtime, "_EXTOBJ", None)
    before = np.geterr()
    token = runtime.quiet_on()
    assert token is not None and np.geterr() == {k: "ignore" for k in before}
    runtime.quiet_off(token)
    assert np.geterr() == before


def test_a_store_column_view_is_kept_while_its_block_is():
    s = SlotStore(5)
    s.write_all(np.arange(5), ((0, (np.arange(5.0), None)),))
    a = s.column(0, None)[0]
    assert s.column(0, None)[0] is a and np.shares_memory(a, s.blocks[0])
    s.write_all(np.arange(5), ((0, ((np.ones(5), np.ones(5)), None)),))   # (a tuple: replaced)
    assert s.column(0, None) is None
    s.write_all(np.arange(5), ((0, (np.full(5, 2.0), None)),))   # (a scalar again: a new block)
    b = s.column(0, None)[0]
    assert b is not a and b.tolist() == [2.0] * 5 and np.shares_memory(b, s.blocks[0])


def _run(backend, faults=(), rounds=7, n=40, program="(distance-to (sense 1))", record="all"):
    rng = np.random.default_rng(5)
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
    k = build_kernel(parse(program),
                     Medium.from_points(rng.uniform(0, 4, (n, 2)), 1.0, weights="mit"),
                     environment=env, rng=np.random.default_rng(5), platform="ideal",
                     faults=faults, record=record, backend=backend)
    tr = k.run(rounds)
    return ([np.asarray(r.value, dtype=float).tobytes() for r in tr.rounds],
            [r.fired.tolist() for r in tr.rounds], dict(k.stats))


def _note(log, got):
    log.append(got is not None)
    return got


FAULTS = (Kill(2.25, devices=(7, 3)), Add(4.15, positions=np.array([[1.0, 1.0]])),
          Poke(3.65, sensor="sense", value=1.0, devices=(10, 11), index=1))


@pytest.mark.parametrize("record", ["all", "final"])
@pytest.mark.parametrize("faults", [(), FAULTS], ids=["steady", "faults"])
@pytest.mark.parametrize("backend", ["fused", "numba"])
def test_the_kept_checks_give_the_general_paths_runs(monkeypatch, backend, faults, record):
    if backend == "numba" and not have_numba():
        pytest.skip("numba not installed")
    from proto_ref.vm.backends import jit

    replays, hoods = [], []
    inner, steady = jit._LazyGroup._replay, Kernel._steady_hood
    monkeypatch.setattr(jit._LazyGroup, "_replay", lambda g, m, ops: _note(
        replays, inner(g, m, ops)))
    monkeypatch.setattr(Kernel, "_steady_hood", lambda k, rows, t: _note(hoods, steady(k, rows, t)))
    lent, lend = [], _BoardReader.lend
    monkeypatch.setattr(_BoardReader, "lend", lambda r, key: _note(lent, lend(r, key)))
    stamps, lag = [], Kernel._board_lag

    def board_lag(k, topo, st, t):
        stamps.append(k._stamps_one is not None)
        return lag(k, topo, st, t)
    monkeypatch.setattr(Kernel, "_board_lag", board_lag)
    fast = _run(backend, faults, record=record)
    # (the one stamp read where the clocks owe their writes: compiled, final records)
    assert sum(stamps) >= 3 or backend == "fused" or record == "all" or faults
    taken = 1 if faults else 3
    assert sum(hoods) >= taken and (backend == "fused" or sum(replays) >= taken)
    assert backend == "fused" or len(lent) >= 2 * taken
    # (left after the first round only where a fault changed one)
    assert (not all(hoods[1:])) == bool(faults)
    # the general path: every check made afresh every round, the executor
    # through the batch's methods, numpy's errstate itself
    monkeypatch.setattr(jit, "_lendable_kept", lambda m, slot, c, v, i: jit._lendable(m, c, v, i))
    monkeypatch.setattr(runtime, "_EXTOBJ", None)
    monkeypatch.setattr(engine.VMExecutor, "_store", staticmethod(lambda batch: None))
    monkeypatch.setattr(jit._LazyGroup, "PLAN", False)
    monkeypatch.setattr(_BoardReader, "lend", None)   # (rows and every asked apart)
    monkeypatch.setattr(Kernel, "_steady_hood", lambda k, rows, t: None)
    monkeypatch.setattr(Kernel, "_board_lag", lambda k, topo, st, t: (
        setattr(k, "_stamps_one", None), lag(k, topo, st, t))[1])   # (the stamps compared)
    assert _run(backend, faults, record=record) == fast
    assert _run("interp", faults, record=record) == fast


@pytest.mark.skipif(not have_numba(), reason="numba not installed")
def test_a_lent_boards_kept_check_is_dropped_when_its_arrays_change():
    from types import SimpleNamespace

    from proto_ref.vm.backends import jit

    calls = []
    inner = jit._lendable

    def counted(m, c, v, i):
        calls.append(1)
        return inner(m, c, v, i)

    m = SimpleNamespace(n_edges=3, n=2, hood_info=SimpleNamespace(self_idx=np.array([0, 2])))
    col, ok, idx = np.zeros(2), np.ones(2, dtype=bool), np.array([0, 1, 1])
    jit._lendable, saved = counted, jit._lendable
    try:
        assert jit._lendable_kept(m, 0, col, ok, idx)
        assert jit._lendable_kept(m, 0, col, ok, idx) and len(calls) == 1   # (kept)
        assert jit._lendable_kept(m, 0, col.copy(), ok, idx) and len(calls) == 2
        bad = np.array([0, 1, 5])   # (out of the column's bounds at a self edge)
        assert not jit._lendable_kept(m, 0, col, ok, bad) and len(calls) == 3
        m.n_edges = 4   # (another batch's edges: asked again, and refused)
        assert not jit._lendable_kept(m, 0, col, ok, idx) and len(calls) == 4
    finally:
        jit._lendable = saved


@pytest.mark.skipif(not have_numba(), reason="numba not installed")
def test_a_group_kernels_plan_is_replayed_only_on_its_own_operands(monkeypatch):
    from proto_ref.vm.backends import jit

    seen = []
    inner = jit._LazyGroup.call

    def call(g, m, *ops):
        seen.append((g, m, ops))
        return inner(g, m, *ops)
    monkeypatch.setattr(jit._LazyGroup, "call", call)
    _run("numba", rounds=4)
    g, m, ops = seen[-1]
    assert g._plan is not None
    general = inner.__get__(g)
    planned = g._replay(m, ops)
    plan = g._plan
    g._plan = None
    assert [a.tobytes() for a in planned] == [a.tobytes() for a in general(m, *ops)]
    g._plan = plan

    def swap(r, j, f):
        out = [list(o) for o in ops]
        fields = list(out[r][0])
        fields[j] = f
        out[r][0] = tuple(fields)
        return [tuple(o) for o in out]
    boards = [(r, j, f) for r, o in enumerate(ops) for j, f in enumerate(o[0])
              if type(f) is jit._Board]
    arrays = [(r, j, f) for r, o in enumerate(ops) for j, f in enumerate(o[0])
              if type(f) is np.ndarray]
    assert boards and arrays
    r, j, b = boards[0]
    assert g._replay(m, swap(r, j, jit._Board(b.column.copy(), b.valid, b.index, b.own))) is None
    assert g._replay(m, swap(r, j, jit._Board(b.column, np.ones(len(b.column), dtype=bool),
                                              b.index, b.own))) is None
    assert g._replay(m, swap(r, j, jit._Board(b.column, b.valid, b.index, b.own, True))) is None
    r, j, f = arrays[0]
    assert g._replay(m, swap(r, j, f.copy())) is None
    valids = [list(o[1]) for o in ops]
    valids[r][j] = np.ones(len(f), dtype=bool)
    assert g._replay(m, [(o[0], tuple(v), o[2]) for o, v in zip(ops, valids)]) is None
    assert g._replay(m, [(o[0], o[1], tuple(o[2]) + (np.zeros(m.n),)) for o in ops]) is None
    info, m.hood_info = m.hood_info, SimpleNamespace(**vars(m.hood_info))
    assert g._replay(m, ops) is None   # (another hood's structure)
    m.hood_info = info
    assert g._replay(m, ops) is not None


@pytest.mark.skipif(not have_numba(), reason="numba not installed")
@pytest.mark.parametrize("change", ["kill", "fresh"])
def test_the_one_stamp_is_forgotten_when_a_stamp_is_written(change):
    rng = np.random.default_rng(5)
    k = build_kernel(parse("(distance-to (sense 1))"),
                     Medium.from_points(rng.uniform(0, 4, (30, 2)), 1.0, weights="mit"),
                     environment=Environment(), rng=np.random.default_rng(5), platform="ideal",
                     record="final", backend="numba")
    k.run(4)
    one = k._stamps_one
    assert one is not None and np.all(k.outbox_stamp == one)
    if change == "kill":
        k.kill(np.array([3]))
    else:
        k.fresh_program(np.array([4]))
    assert k._stamps_one is None


@pytest.mark.parametrize("order", ["C", "F"])
def test_a_stores_memory_order_changes_no_value(order):
    n, rows = 6, np.arange(6)
    s, ref = SlotStore(n, order=order), SlotStore(n)
    d, v = np.arange(6.0), -np.arange(6.0)
    mask = np.array([1, 1, 0, 1, 1, 1], dtype=bool)
    for store in (s, ref):
        store.write_all(rows, ((0, ((d, v), None)), (1, (d, mask))))
        store.write(0, np.array([4, 1]), (np.array([9.0, 8.0]), np.array([7.0, 6.0])),
                    np.array([True, False]))
        store.clear(np.array([2]))
    assert s.blocks[0].flags.f_contiguous == (order == "F")
    for key, sub in ((0, rows), (0, np.array([5, 1, 4])), (1, rows), (1, np.array([3, 2]))):
        (a, ka), (b, kb) = s.read(key, sub), ref.read(key, sub)
        a, b = (a if isinstance(a, tuple) else (a,)), (b if isinstance(b, tuple) else (b,))
        assert [x.tobytes() for x in a] == [y.tobytes() for y in b] and ka.tolist() == kb.tolist()


@pytest.mark.skipif(not have_numba(), reason="auto is fused without numba anyway")
def test_auto_on_a_medium_below_the_vm_kernels_runs_fused(monkeypatch):
    # (no batch of it reaches AutoMachine.min_edges: the fused machine, its
    # shortcuts included; the same bits as the numba machine's fallback)
    from proto_ref.vm.backends import jit
    from proto_ref.vm.backends.fused import FusedMachine
    from proto_ref.vm.backends.jit import AutoMachine

    monkeypatch.setattr(jit, "_WARM", set())      # (no numba run of it in this process)
    medium = Medium.from_points(np.random.default_rng(5).uniform(0, 4, (40, 2)), 1.0)
    assert engine._small_auto("auto", medium, 40) == "fused"
    assert engine._small_auto("auto", medium, 41) == "auto"  # (devices to be added)
    assert engine._small_auto("numba", medium, 40) == "numba"
    small = _run("auto", record="final")
    monkeypatch.setattr(AutoMachine, "min_edges", 0)
    assert engine._small_auto("auto", medium, 40) == "auto"
    assert small[:2] == _run("auto", record="final")[:2]
    k = build_kernel(parse("(distance-to (sense 1))"), medium, platform="ideal", backend="auto")
    assert type(k.executor.machine) is AutoMachine
    monkeypatch.setattr(AutoMachine, "min_edges", 1 << 15)
    jit._WARM.clear()                 # (that run made its kernels warm)
    k = build_kernel(parse("(distance-to (sense 1))"), medium, platform="ideal", backend="auto")
    assert type(k.executor.machine) is FusedMachine


@pytest.mark.skipif(not have_numba(), reason="auto is fused without numba anyway")
def test_auto_keeps_the_kernels_of_a_script_this_process_ran_on_numba(monkeypatch):
    # (their load is paid: on a small medium auto takes them on every batch)
    from proto_ref.compiler.api import compile_program
    from proto_ref.vm.backends import jit
    from proto_ref.vm.backends.jit import AutoMachine

    monkeypatch.setattr(jit, "_WARM", set())
    program = "(distance-to (sense 1))"
    medium = Medium.from_points(np.random.default_rng(5).uniform(0, 4, (40, 2)), 1.0)
    script = compile_program(parse(program))
    cold = _run("auto", record="final")
    assert not jit.warm_script(script)
    assert engine._small_auto("auto", medium, 40, script) == "fused"
    on_numba = _run("numba", record="final")
    assert jit.warm_script(script)
    assert not jit.warm_script(compile_program(parse("(sum-hood 1)")))
    assert engine._small_auto("auto", medium, 40, script) == "auto"
    k = build_kernel(parse(program), medium, platform="ideal", backend="auto")
    assert type(k.executor.machine) is AutoMachine
    k.run(2)
    assert k.executor.machine.use_jit            # below min_edges, the kernels
    warm = _run("auto", record="final")
    assert cold[:2] == on_numba[:2] == warm[:2]
