"""A steady round's short paths through the fused and numba glue: a group
kernel's compiled replay (``_LazyGroup.fast``), the literals and literal
``elt``s read in the round's own frame. Each gives the general path's
bits, and a fast path answers None (the general path runs) wherever what
it kept differs."""

from types import SimpleNamespace

import numpy as np
import pytest

from proto_ref.kernel.engine import build_kernel
from proto_ref.kernel.faults import Add, Kill, Poke
from proto_ref.language.loader import parse
from proto_ref.semantics.medium import Medium
from proto_ref.space.sensors import Environment
from proto_ref.vm.backends import have_numba

needs_numba = pytest.mark.skipif(not have_numba(), reason="numba not installed")

FAULTS = (Kill(2.25, devices=(7, 3)), Add(4.15, positions=np.array([[1.0, 1.0]])),
          Poke(3.65, sensor="sense", value=1.0, devices=(10, 11), index=1))


def _kernel(backend, faults=(), n=40, program="(distance-to (sense 1))", record="all"):
    rng = np.random.default_rng(5)
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
    return build_kernel(parse(program),
                        Medium.from_points(rng.uniform(0, 4, (n, 2)), 1.0, weights="mit"),
                        environment=env, rng=np.random.default_rng(5), platform="ideal",
                        faults=faults, record=record, backend=backend)


def _bits(k, rounds):
    tr = k.run(rounds)
    return ([np.asarray(r.value, dtype=float).tobytes() for r in tr.rounds],
            [r.fired.tolist() for r in tr.rounds])


def _groups(k):
    from proto_ref.vm.backends import jit

    g = k.executor.machine._fn.__globals__
    return [v for v in g.values() if type(v) is jit._LazyGroup]


@needs_numba
@pytest.mark.parametrize("faults", [(), FAULTS], ids=["steady", "faults"])
@pytest.mark.parametrize("program", ["(distance-to (sense 1))",
                                     "(min-hood+ (+ (nbr (sense 1)) (nbr-range)))"])
def test_the_fast_group_path_gives_the_general_paths_bits(monkeypatch, faults, program):
    from proto_ref.vm.backends import jit

    k = _kernel("numba", faults, program=program)
    fast = _bits(k, 14)
    if program.startswith("(distance"):
        groups = _groups(k)
        assert groups and all(g.fast is not jit._no_fast for g in groups)   # (taken)
    monkeypatch.setattr(jit._LazyGroup, "FAST_AFTER", 1 << 30)   # (never compiled)
    assert _bits(_kernel("numba", faults, program=program), 14) == fast
    monkeypatch.setattr(jit._LazyGroup, "PLAN", False)            # (no plan at all)
    assert _bits(_kernel("numba", faults, program=program), 14) == fast
    assert _bits(_kernel("interp", faults, program=program), 14) == fast


@needs_numba
def test_the_fast_group_path_answers_none_where_an_operand_differs():
    from proto_ref.vm.backends import jit

    seen = []
    k = _kernel("numba")
    (g,) = _groups(k)
    inner = g.fast

    k.run(10)
    assert g.fast is not jit._no_fast
    inner = g.fast

    def noted(M, *ops):
        seen.append((M, ops))
        return inner(M, *ops)
    g.fast = noted
    k.run(11)
    m, ops = seen[-1]
    m.hood_info = k.executor.machine._last_info   # (the batch's, as in the round)
    saved = (m.n, m.n_edges, m.hood, m.use_jit)
    # the operands as the round handed them: the same values as the general call
    got = inner(m, *ops)
    assert got is not None
    general = jit._LazyGroup.call.__get__(g)
    layout, flat = [], list(ops)
    for r in g.regions:
        nf, nl = len(r.fields), len(r.locals)
        layout.append((tuple(flat[:nf]), tuple(flat[nf:2 * nf]), tuple(flat[2 * nf:2 * nf + nl])))
        flat = flat[2 * nf + nl:]
    again = general(m, *layout)
    assert [a.tobytes() for a in got] == [a.tobytes() for a in again]
    inner = g.fast     # (the general call above replanned: its own fast path, the same checks)
    if inner is jit._no_fast:
        inner = g._fast_of(g._plan)
    assert inner(m, *ops) is not None

    def swapped(i, v):
        out = list(ops)
        out[i] = v
        return inner(m, *out)

    boards = [i for i, v in enumerate(ops) if type(v) is jit._Board]
    arrays = [i for i, v in enumerate(ops) if type(v) is np.ndarray]
    assert boards and arrays
    b = ops[boards[0]]
    assert swapped(boards[0], jit._Board(b.column.copy(), b.valid, b.index, b.own)) is None
    assert swapped(boards[0], jit._Board(b.column, np.ones(len(b.column), dtype=bool),
                                         b.index, b.own)) is None
    assert swapped(boards[0], jit._Board(b.column, b.valid, b.index.copy(), b.own)) is None
    assert swapped(boards[0], jit._Board(b.column, b.valid, b.index, b.own, True)) is None
    assert swapped(boards[0], b.own) is None     # (a column where a board was)
    edge = [i for i in arrays if ops[i].shape == (m.n_edges,)]
    assert edge and swapped(edge[0], ops[edge[0]].copy()) is None   # (not the kept range)
    # a validity passed with a kept edge field
    first_valid = len(g.regions[0].fields) + [i for i in range(len(g.regions[0].fields))
                                              if type(ops[i]) is not jit._Board][0]
    assert swapped(first_valid, np.ones(m.n_edges, dtype=bool)) is None
    local = [i for i in arrays if ops[i].shape == (m.n,)]
    assert local
    col = ops[local[0]]
    assert swapped(local[0], np.repeat(col, 2)[::2]) is None         # (strided)
    assert swapped(local[0], col.astype(np.float32)) is None
    assert swapped(local[0], col[:-1]) is None
    assert swapped(local[0], tuple([col])) is None
    m.use_jit = False
    assert inner(m, *ops) is None
    m.use_jit = True
    info, m.hood_info = m.hood_info, SimpleNamespace(**vars(m.hood_info))
    assert inner(m, *ops) is None      # (another hood's structure)
    m.hood_info = info
    m.n_edges += 1
    assert inner(m, *ops) is None
    m.n, m.n_edges, m.hood, m.use_jit = saved
    assert inner(m, *ops) is not None


@needs_numba
def test_a_call_on_the_general_path_drops_the_fast_path():
    from proto_ref.vm.backends import jit

    k = _kernel("numba")
    k.run(10)
    (g,) = _groups(k)
    kept, plan = g.fast, g._plan
    assert kept is not jit._no_fast
    # a round the fast path refuses: the call replays the same plan, whose
    # compiled fast path (the same one) is taken again
    g.fast = lambda *ops: None
    k.run(11)
    assert g._plan is plan and g.fast is kept
    # a call that plans anew: no fast path until the new plan has recurred
    g.fast, g._plan = jit._no_fast, None
    k.run(12)
    assert g._plan is not None and g._plan is not plan and g.fast is jit._no_fast
    k.run(12 + jit._LazyGroup.FAST_AFTER)
    assert g.fast is not jit._no_fast and g.fast is not kept


@pytest.mark.parametrize("backend", ["fused"] + (["numba"] if have_numba() else []))
def test_the_round_reads_the_kept_literals_and_literal_elts(backend):
    k = _kernel(backend)
    src = k.executor.machine.fused_source
    assert "_LT.get((" in src and "type(v" in src       # (read in the round's frame)
    bits = _bits(k, 8)
    assert bits == _bits(_kernel("interp"), 8)
    m = k.executor.machine
    from proto_ref.vm.backends import fused_rt as rt

    for (key, rows), v in list(m._literals.items()):
        assert rt.literal(m, key, None, rows) is v   # (the memo's own value)


@pytest.mark.parametrize("backend", ["fused"] + (["numba"] if have_numba() else []))
@pytest.mark.parametrize("program", ["(2nd (rep (tup 0 1) (tup (1st x) (+ (2nd x) 1))))",
                                     "(let ((p (tup (sense 1) 2 3))) (+ (1st p) (3rd p)))"])
def test_a_nth_of_a_tuple_read_in_the_round_gives_the_tables(backend, program):
    program = program.replace("(rep (tup 0 1) (tup (1st x)", "(rep x (tup 0 1) (tup (1st x)")
    k = _kernel(backend, program=program)
    assert "type(" in k.executor.machine.fused_source
    assert _bits(k, 6) == _bits(_kernel("interp", program=program), 6)


@needs_numba
def test_a_kernels_entry_point_is_its_one_overloads_else_the_dispatcher():
    from numba import njit

    from proto_ref.vm.backends.jit_tail import entry_point

    @njit("float64(float64[::1])")
    def one(a):
        return a.sum()

    ep = entry_point(one)
    assert ep is not one and ep(np.arange(4.0)) == one(np.arange(4.0)) == 6.0

    @njit
    def many(a):
        return a[0]
    many(np.zeros(1))
    many(np.zeros(1, dtype=np.int64))
    assert entry_point(many) is many       # (two overloads: the dispatcher chooses)
    assert entry_point(len) is len         # (no overloads at all)


@needs_numba
def test_the_fast_paths_call_the_kernels_entry_points():
    k = _kernel("numba", record="final")
    k.run(10)
    (g,) = _groups(k)
    fn = g.fast.__globals__["FN"]
    assert fn is not g._plan[4] and fn.__name__ == g._plan[4].__name__ == "_kernel"
    tails = [v for v in k.executor.machine._fn.__globals__.values()
             if type(v).__name__ == "LazyTail"]
    assert tails and all(t.ep is not None and t.ep is not t.fn for t in tails)
