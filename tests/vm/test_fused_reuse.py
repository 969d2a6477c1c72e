"""What the fused backends compute once instead of twice, and when they may not.

Two ``nbr`` of one value under one restriction (the two ``nbr d`` of
distance-to) read the neighbours' exports once when the driver vouches the
two slots arrived identical (``received.same``); the run stays the
interpreter's bit for bit, and a driver that says nothing (or says no)
gets every slot gathered.
"""

from __future__ import annotations

import numpy as np
import pytest

from proto_ref.kernel import engine
from proto_ref.kernel.store import same_bits
from proto_ref.language.loader import parse
from proto_ref.vm.backends import available

from .helpers import make_medium
from .test_backends import assert_same_runs

OTHERS = [b for b in available() if b != "interp"]
TWICE = "(let ((x (rep t 0 (+ t (1st (coord)))))) (tup (min-hood+ (nbr x)) (max-hood (nbr x))))"


def _counting(monkeypatch, lend=True):
    """Count the gathers of every export slot the kernel's readers serve
    (``lend``: lend the blackboard to compiled kernels, ``received.rows``)."""
    from proto_ref.kernel.kernel import Kernel

    calls: dict = {}
    inner = Kernel._reader
    monkeypatch.setattr(Kernel, "_reader",
                        lambda self, topo, board: _wrap(inner(self, topo, board), calls, lend))
    return calls


def _wrap(received, calls, lend=False):
    """``received`` counting its calls by key into ``calls``; the board lent
    (``received.rows``) only if ``lend`` (otherwise every read is a gather)."""
    def counted(key):
        calls[key] = calls.get(key, 0) + 1
        return received(key)
    counted.fresh, counted.same = received.fresh, received.same
    counted.rows = received.rows if lend else (lambda key: None)
    return counted


def _runner(prog, medium, rounds, platform="ideal"):
    """``run(backend)``: the same seeded run of ``prog`` on any backend."""
    prog = parse(prog) if isinstance(prog, str) else prog
    return lambda b: engine.run(prog, medium, rounds=rounds, platform=platform,
                                rng=np.random.default_rng(1), backend=b)


def _interp_counts(run, calls) -> dict:
    """The gathers an interpreted ``run`` makes, by key (``calls`` left empty)."""
    calls.clear()
    run("interp")
    counts = dict(calls)
    calls.clear()
    return counts


@pytest.mark.parametrize("backend", OTHERS)
def test_second_nbr_of_a_value_is_not_gathered(monkeypatch, backend):
    calls = _counting(monkeypatch, lend=False)
    run = _runner(TWICE, make_medium(40, 2), 5)
    assert_same_runs(lambda: run("interp"), lambda: run(backend))
    interp = _interp_counts(run, calls)
    run(backend)
    slots = sorted(interp)
    assert len(slots) == 2 and interp[slots[0]] == interp[slots[1]] == 5
    # the first round hears nothing (no slot stored yet: both asked), then one gather
    assert calls[slots[0]] == 5 and calls[slots[1]] == 1, (calls, interp)


@pytest.mark.parametrize("backend", OTHERS)
def test_slots_that_differ_are_gathered(monkeypatch, backend):
    """A driver that cannot vouch for the slots (``same`` false): both gathered."""
    from proto_ref.kernel.kernel import Kernel

    from proto_ref.kernel.grouping import TableJoin

    inner, inner_join = Kernel._reader, TableJoin._reader

    def differ(received):
        received.same = lambda key, other: False
        return received
    calls = _counting(monkeypatch)
    monkeypatch.setattr(Kernel, "_reader",
                        lambda self, t, b: _wrap(differ(inner(self, t, b)), calls))
    # (a table platform's grouped batches are read through the group's join)
    monkeypatch.setattr(TableJoin, "_reader",
                        lambda self, idx: _wrap(differ(inner_join(self, idx)), calls))
    run = _runner(TWICE, make_medium(40, 2), 4, platform="swarmbot")
    assert_same_runs(lambda: run("interp"), lambda: run(backend))
    calls.clear()
    run(backend)
    assert len(calls) == 2 and len(set(calls.values())) == 1


def test_same_bits_tells_zeros_and_nans_apart():
    a = np.array([[0.0], [np.nan], [1.0]])
    assert same_bits(a, a.copy())
    assert not same_bits(a, np.array([[-0.0], [np.nan], [1.0]]))
    assert not same_bits(a, np.array([[0.0], [np.nan], [1.0], [2.0]]))
    assert same_bits(np.zeros((3, 0)), np.zeros((3, 0)))


def _ideal_runs(text, rounds=4):
    from .test_backends import _ideal
    for backend in OTHERS:
        assert_same_runs(lambda: _ideal(text, "interp", rounds=rounds),
                         lambda: _ideal(text, backend, rounds=rounds))


@pytest.mark.parametrize("text", [
    # zeros of both signs at different devices: a local is uniform only bit for bit
    "(let ((z (* 0 (- (1st (coord)) 0.5)))) (tup (min-hood (* (nbr-range) z)) "
    "(max-hood+ (+ z (nbr-lag))) (any-hood (< (nbr-range) z))))",
    # a uniform local (dt, a literal) against fields, then the same local gathered
    "(tup (min-hood+ (+ (nbr-lag) (dt) 1)) (max-hood (- (dt) (nbr-range))) "
    "(sum-hood (nbr (dt))) (min-hood (nbr-range)))",
    # elt with a literal index, mux of tuples of one shape and of two
    "(tup (elt (tup 1 2 3) 2) (mux (< (1st (coord)) 0.5) (tup 1 (tup 2 3)) (tup 4 (tup 5 6))) "
    "(mux (< (2nd (coord)) 0.5) (tup 1 2) (tup 3)) (mux (> (1st (coord)) 0.2) 7 (tup 8)))",
])
def test_uniform_locals_literals_and_muxes_identical(text):
    _ideal_runs(text)


@pytest.mark.parametrize("text", ["(elt (tup 1 2) -1)", "(elt (tup 1 2) 2)",
                                  "(elt (tup 1 2) 0.5)"])
def test_literal_index_errors_are_the_interpreters(text):
    _ideal_runs(text, rounds=2)


@pytest.mark.parametrize("backend", OTHERS)
def test_round_invariant_edge_arithmetic_is_kept(backend):
    """On the ideal platform ``(+ (nbr-lag) (dt))`` has the same operands every
    round (the kernel's read-only lags, a uniform dt): computed once, and the
    run is still the interpreter's."""
    medium = make_medium(40, 2)
    prog = parse("(distance-to (< (1st (coord)) 0.3))")
    run = _runner(prog, medium, 6)
    assert_same_runs(lambda: run("interp"), lambda: run(backend))
    k = engine.build_kernel(prog, medium, platform="ideal", rng=np.random.default_rng(1),
                            backend=backend)
    k.run(6)
    kept = k.executor.machine._invariants
    if backend == "fused":     # (numba computes it inside the summary's kernel)
        assert kept and all(not v.flags.writeable for _, v in kept.values())


def _table(indptr, is_self, x, how, plus):
    """The interpreter's reduction: the table's ``where`` and numpy's ``reduceat``."""
    from proto_ref.language.prim_impl.hood import _segment_reduce

    ident = np.inf if how == "min" else -np.inf
    ufunc = np.minimum if how == "min" else np.maximum
    return _segment_reduce(ufunc, np.where(is_self, ident, x) if plus else x, indptr, ident)


@pytest.mark.skipif("numba" not in OTHERS, reason="numba not installed")
@pytest.mark.parametrize("text,how,plus", [("(min-hood+ (+ (nbr x) (nbr-range)))", "min", True),
                                           ("(max-hood (* (nbr x) 1))", "max", False)])
@pytest.mark.parametrize("by_row", [False, True])
def test_two_accumulator_folds_are_the_tables(text, how, plus, by_row):
    """The numba kernels fold floats with two accumulators; a segment whose
    extremum is a zero or a nan is reduced again by numpy's ``reduceat``:
    bit for bit the interpreter's reduction, zeros of both signs and nans of
    both signs included (numpy's SIMD lanes make the positive nan of any
    nan they meet, and keep the later of equal zeros: not a sequential fold)."""
    from types import SimpleNamespace

    from proto_ref.compiler.api import compile_program
    from proto_ref.vm.backends.jit import JitMachine, _Lazy, _selfs

    script = compile_program(parse(f"(let ((x (rep t 0 (+ t 1)))) {text})"))
    m = JitMachine(script)
    lazy = [o for o in m._fn.__globals__.values() if isinstance(o, _Lazy)]
    assert len(lazy) == 1
    rng = np.random.default_rng(0)
    # rows short and long (SIMD lanes and tails); by row (``jit._selfs``):
    # every row holds its self edge, anywhere in its run
    deg = rng.integers(1 if by_row else 0, 40, 400)
    indptr = np.concatenate([[0], np.cumsum(deg)]).astype(np.int64)
    e = int(indptr[-1])
    is_self = np.zeros(e, dtype=bool)
    self_idx = indptr[:-1] + (rng.integers(0, 1 << 20, len(deg)) % np.maximum(deg, 1))
    is_self[self_idx[deg > 0]] = True
    pool = np.array([0.0, -0.0, np.nan, -np.nan, 1.5, -2.0, np.inf, -np.inf, 0.0, -0.0])
    x = pool[rng.integers(0, len(pool), e)]
    x[indptr[1:-1:3][deg[:-1:3] > 0] - 1] = -np.nan         # nans in the tails too
    ranges = np.full(e, -0.0)               # x + -0.0 keeps both zeros
    n_fields = lazy[0].n_fields
    fields = (x, ranges) if n_fields == 2 else (x,)
    machine = SimpleNamespace(n=len(deg), n_edges=e, hood_info=SimpleNamespace(
        indptr_i64=indptr, is_self_b=is_self, n=len(deg), self_idx=self_idx,
        self_in_order=by_row))
    got = lazy[0].call(machine, fields, (None,) * n_fields,
                       tuple([np.ones(len(deg))] * lazy[0].n_locals))
    want = _table(indptr, is_self, x + ranges if n_fields == 2 else x * 1, how, plus)
    assert np.array_equal(got.view(np.int64), want.view(np.int64))
    assert _selfs(machine.hood_info)[0] is by_row
    # (the rows meet both nans and both zeros)
    assert {0x7FF8000000000000, 0xFFF8000000000000, 0, 1 << 63} <= set(
        want.view(np.uint64).tolist())


def test_invariants_and_first_steps_in_blocks(monkeypatch):
    """A batch run in blocks (each a view of the batch's read-only lags): one
    kept result per block, found again every round; the n-ary fold's first
    step taken by the binary operation of the same operands; the
    interpreter's run."""
    from proto_ref.kernel import topology

    small = topology.block_bounds
    monkeypatch.setattr(topology, "block_bounds", lambda indptr, block_edges=0: small(indptr, 90))
    medium = make_medium(40, 2)
    prog = parse("(distance-to (< (1st (coord)) 0.3))")

    def run(b, rounds=6):
        k = engine.build_kernel(prog, medium, platform="ideal", rng=np.random.default_rng(1),
                                backend=b, record="all")
        return k, k.run(rounds)
    assert_same_runs(lambda: run("interp")[1], lambda: run("fused")[1])
    k, _ = run("fused", 3)
    m = k.executor.machine
    kept = dict(m._invariants)
    steps = []
    inner = m.step
    m.step = lambda inp: steps.append(inp.hood.n) or inner(inp)
    k.run(6)     # (to the sixth round)
    assert len(steps) > 3 and len(kept) > 1          # several blocks a round
    assert m._invariants.keys() == kept.keys()
    assert all(m._invariants[key][1] is kept[key][1] for key in kept)
    assert m._pairs == {} and "partial=" in m.fused_source


BOARD = [
    TWICE,
    # an nbr under a restriction: the board's validity has holes (pattern 3)
    "(let ((x (rep t 0 (+ t (1st (coord)))))) (if (< (2nd (coord)) 0.5) "
    "(tup (min-hood (+ (nbr x) (nbr-range))) (max-hood+ (< (nbr x) 0.7))) (tup 0 0)))",
    # an nbr also used outside a kernel: gathered as before
    "(let ((x (rep t 0 (+ t 1)))) (tup (min-hood+ (nbr x)) (sum-hood (nbr x))))",
    # a presence place (nbr-range's) every device posted: no edge array either
    "(let ((x (rep t 0 (+ t 1)))) (min-hood (+ (nbr x) (nbr-range))))",
]


@pytest.mark.parametrize("backend", OTHERS)
@pytest.mark.parametrize("text", BOARD)
def test_nbr_reads_the_board(monkeypatch, text, backend):
    """Where the driver lends its blackboard (``received.rows``) an nbr is read
    from it: gathered by the fused code into its own buffer, or, read only
    by compiled kernels, not gathered at all (the kernels read the column
    where they need a neighbour); the run is the interpreter's, and the
    reader is asked only before the slot is on the board."""
    calls = _counting(monkeypatch)
    medium = make_medium(40, 2)
    run = _runner(text, medium, 5)
    assert_same_runs(lambda: run("interp"), lambda: run(backend))
    interp = _interp_counts(run, calls)
    k = engine.build_kernel(parse(text), medium, platform="ideal",
                            rng=np.random.default_rng(1), backend=backend)
    k.run(5)
    assert k.executor.machine.fallbacks == 0
    # (the first round: nothing on the board yet, every slot gathered; a
    # presence slot, nbr-range's, is read every round)
    nbrs = len(interp) if "(if" not in text else text.count("(nbr ")
    assert sorted(calls.get(key, 0) for key in interp)[:nbrs] == [1] * nbrs


@pytest.mark.parametrize("backend", OTHERS)
def test_presence_vouched_by_every_is_not_read(monkeypatch, backend):
    """A table group that vouches a slot arrived on every edge (``received.every``)
    is not asked for its presence places (distance-to's nbr-range, nbr-lag): the
    validity is all true; the run stays the interpreter's bit for bit. (Counted:
    the reads of a slot the table holds.)"""
    from proto_ref.kernel.grouping import TableJoin

    calls: dict = {}
    inner = TableJoin._reader
    lend = [False]

    def counted(self, idx):
        received = inner(self, idx)

        def held(key):
            got = received(key)
            if got is not None:
                calls[key] = calls.get(key, 0) + 1
            return got
        held.fresh, held.same, held.every = received.fresh, received.same, received.every
        held.rows = received.rows if lend[0] else (lambda key: None)
        return held
    monkeypatch.setattr(TableJoin, "_reader", counted)
    run = _runner("(distance-to (sense 1))", make_medium(40, 2), 4, platform="swarmbot")
    assert_same_runs(lambda: run("interp"), lambda: run(backend))
    interp = _interp_counts(run, calls)
    run(backend)
    # the interpreter reads its five slots; the fused code the first nbr d only
    # (the second is the same, ``received.same``; the others presence places)
    first = min(interp)
    assert len(interp) == 5 and calls == {first: interp[first]}, (interp, calls)
    # the group's columns lent (``received.rows``): none is copied out at all
    lend[0] = True
    assert_same_runs(lambda: run("interp"), lambda: run(backend))
    calls.clear()
    run(backend)
    assert calls == {}, calls


@pytest.mark.parametrize("backend", OTHERS)
def test_lent_table_columns_with_absent_neighbours(monkeypatch, backend):
    """A table group's columns lent over the edges (``received.rows``, no index)
    with some neighbours absent (an nbr in a branch not every device takes):
    min/max-hood with and without the self edge, sums, the interpreter's bits;
    on numba the kernels read the columns with their validity (variant 2|4|1)."""
    from proto_ref.vm.backends import jit

    prog = ("(if (< (1st (coord)) 0.5) "
            "(tup (min-hood (+ (nbr (2nd (coord))) (nbr-range))) (max-hood+ (nbr (mid))) "
            "(min-hood (nbr (mid))) (sum-hood (nbr (2nd (coord))))) (tup 0 0 0 0))")
    used = set()
    operands = jit._Lazy.operands

    def spy(self, fields, valids, m=None):   # (a region's call, alone or in a group kernel)
        got = operands(self, fields, valids, m)
        used.add(got[0])
        return got
    monkeypatch.setattr(jit._Lazy, "operands", spy)
    run = _runner(prog, make_medium(60, 3), 5, platform="swarmbot")
    assert_same_runs(lambda: run("interp"), lambda: run(backend))
    if backend == "numba":
        assert any(7 in v for v in used), used
