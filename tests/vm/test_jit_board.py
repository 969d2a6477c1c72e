"""The numba backend's reads of a lent blackboard (``jit.nbr_board``): a
second nbr of one value reads the first's board, and an index a kernel
reads unchecked at the self edges is lent only when in bounds there."""

from types import SimpleNamespace

import numpy as np
import pytest

from proto_ref.kernel import engine, topology
from proto_ref.language.loader import parse
from proto_ref.vm.backends import have_numba
from proto_ref.vm.backends import jit

from .helpers import make_medium
from .test_backends import assert_same_runs

needs_numba = pytest.mark.skipif(not have_numba(), reason="numba not installed")


def _interp_and_auto_alike(text, medium, rounds, seed, platform="ideal"):
    """``text`` run on the interpreter and on ``auto`` gives the same runs."""
    def run(b):
        return engine.run(parse(text), medium, rounds=rounds, platform=platform,
                          rng=np.random.default_rng(seed), backend=b)
    assert_same_runs(lambda: run("interp"), lambda: run("auto"))


TWICE = "(let ((x (rep t 0 (+ t (1st (coord)))))) (tup (min-hood+ (nbr x)) (max-hood (nbr x))))"


@needs_numba
@pytest.mark.parametrize("program", [TWICE, "(distance-to (< (1st (coord)) 0.4))"])
def test_a_second_board_nbr_reads_the_first_board(monkeypatch, program):
    monkeypatch.setattr(topology.block_bounds, "__defaults__", (60,))   # many blocks
    monkeypatch.setattr(jit.AutoMachine, "min_edges", 0)   # (kernels compiled as used)
    monkeypatch.setattr(jit, "SAME_ROWS", 0)   # (a small swarm asks too)
    made = []
    inner = jit.nbr_board

    def spy(m, inp, slot, value, first_slot=None, first=None, first_k=None):
        got = inner(m, inp, slot, value, first_slot, first, first_k)
        made.append((first, got[0]))
        return got
    monkeypatch.setattr(jit, "nbr_board", spy)
    _interp_and_auto_alike(program, make_medium(60, 2), rounds=5, seed=1)
    again = [(first, got) for first, got in made if type(first) is jit._Board]
    assert again and all(got is first for first, got in again)


@needs_numba
def test_a_small_swarms_second_board_nbr_is_its_own_column(monkeypatch):
    """Under ``SAME_ROWS`` devices the second nbr of a value is not compared
    with the first (``received.same`` never asked): its own board, the same
    values as the interpreter's."""
    monkeypatch.setattr(jit.AutoMachine, "min_edges", 0)
    made, asked = [], []
    inner = jit.nbr_board

    def spy(m, inp, slot, value, first_slot=None, first=None, first_k=None):
        same = getattr(inp.received, "same", None)
        if same is not None and not getattr(same, "spied", False):
            def counted(a, b, same=same):
                asked.append((a, b))
                return same(a, b)
            counted.spied = True
            inp.received.same = counted
        before = len(asked)
        got = inner(m, inp, slot, value, first_slot, first, first_k)
        made.append((first, got[0], len(asked) - before))
        return got
    monkeypatch.setattr(jit, "nbr_board", spy)
    _interp_and_auto_alike(TWICE, make_medium(60, 2), rounds=5, seed=1)
    again = [(first, got, n) for first, got, n in made if type(first) is jit._Board]
    assert again and all(type(got) is jit._Board and got is not first and n == 0
                         for first, got, n in again)


def _machine(self_idx):
    return SimpleNamespace(hood_info=SimpleNamespace(self_idx=np.asarray(self_idx, dtype=np.int64)))


def test_an_index_is_lent_only_in_bounds_at_the_self_edges():
    m = _machine([0, 2])
    index = np.array([4, 1, 3, 0])           # self edges 0 and 2 read 4 and 3
    assert not jit._self_index_in(m, index, 4)
    assert jit._self_index_in(m, index, 5)
    assert jit._self_index_in(m, index, 5)   # (asked again: the memo's answer)
    assert not jit._self_index_in(m, np.array([-1, 0, 1, 2]), 5)
    assert jit._self_index_in(_machine([]), np.zeros(0, dtype=np.int64), 0)


X = "(let ((x (rep t 0 (+ t (1st (coord))))) (z (- (1st (coord)) (1st (coord))))) "
GROUPED = X + "(tup (min-hood+ (nbr x)) (max-hood (* (nbr z) -1)) (any-hood (> (nbr-range) 0.2))))"
CHAINED = X + "(max-hood (+ (nbr x) (min-hood (nbr x)))))"
SCOPED = X + "(tup (min-hood (nbr x)) (if (< x 0.5) (max-hood (nbr x)) 0)))"
NANS = X + "(tup (min-hood (/ (nbr z) (nbr z))) (max-hood+ (nbr z)) (min-hood+ (- (nbr z)))))"


@needs_numba
def test_summaries_share_a_kernel_only_when_independent_in_one_scope():
    from proto_ref.compiler.api import compile_program

    def kernels(text):
        # (auto's translation: the same source, no kernel compiled at load)
        return jit.AutoMachine(compile_program(parse(text))).fused_source.count("rt_jit_ready")
    # (the second reads the first's value; the second is in a branch)
    assert [kernels(t) for t in (GROUPED, CHAINED, SCOPED)] == [1, 2, 2]


@needs_numba
@pytest.mark.parametrize("platform", ["ideal", "swarmbot"])
@pytest.mark.parametrize("text", [GROUPED, NANS])
def test_a_group_kernel_is_the_interpreter(monkeypatch, platform, text):
    """Chunks ending inside the batch; zeros of both signs and nans refolded
    by numpy (the ``_fold_two`` regions); the board and a table's columns."""
    monkeypatch.setattr(jit, "GROUP_ROWS", 7)
    monkeypatch.setattr(jit.AutoMachine, "min_edges", 0)   # (kernels compiled as used)
    calls = []
    inner = jit._LazyGroup.call

    def call(self, m, *operands):
        calls.append(m.n)
        return inner(self, m, *operands)
    monkeypatch.setattr(jit._LazyGroup, "call", call)
    _interp_and_auto_alike(text, make_medium(50, 4), rounds=4, seed=2, platform=platform)
    assert calls and max(calls) > 7        # (group kernels ran, over several chunks)


@needs_numba
def test_kernels_taking_the_self_edges_by_edge_are_the_interpreter(monkeypatch):
    """A hood whose self edges are not one per row in row order passes the
    edges' mask (``jit._selfs``): those kernels' results, on every kind of
    region (the ``_fold_two`` refolds included), are the interpreter's too."""
    monkeypatch.setattr(jit, "GROUP_ROWS", 7)
    monkeypatch.setattr(jit.AutoMachine, "min_edges", 0)
    seen = []

    def by_edge(info):
        seen.append(info.self_in_order)
        return False, info.is_self_b
    monkeypatch.setattr(jit, "_selfs", by_edge)
    _interp_and_auto_alike(NANS, make_medium(50, 4), rounds=3, seed=2)
    assert seen and all(seen)     # (every kernel hood's would be taken by row)


LAGGED = X + "(tup (min-hood (+ (nbr x) (nbr-lag))) (max-hood+ (* (nbr-lag) (nbr x)))))"
LAG_ALONE = X + "(min-hood (- (nbr x) (nbr-lag))))"


@needs_numba
@pytest.mark.parametrize("text", ["(distance-to (< (1st (coord)) 0.4))", LAGGED, LAG_ALONE])
def test_lean_operands_are_the_interpreter(monkeypatch, text):
    """A large static batch's kernels read int32 board indices and a uniform
    lag as one value (the self edge's 0.0 where a summary reads it)."""
    monkeypatch.setattr(topology.block_bounds, "__defaults__", (60,))   # many blocks
    monkeypatch.setattr(jit.AutoMachine, "min_edges", 0)   # (kernels compiled as used)
    monkeypatch.setattr(jit, "LEAN_EDGES", 0)
    patterns = []
    inner = jit._Lazy.operands

    def operands(self, fields, valids, m=None):
        got = inner(self, fields, valids, m)
        patterns.append(got[0])
        return got
    monkeypatch.setattr(jit._Lazy, "operands", operands)
    _interp_and_auto_alike(text, make_medium(60, 2), rounds=5, seed=1)
    flags = {p for pattern in patterns for p in pattern}
    assert any(p & 8 for p in flags) and any(p & 16 for p in flags)


def test_a_board_index_is_copied_when_seen_again():
    m = SimpleNamespace(fused_rounds=3)
    index = np.arange(5)
    assert jit._index32(m, index, 5) is None            # first seen this round
    assert jit._index32(m, index, 5) is None            # (again in the same round)
    m.fused_rounds = 4
    copy = jit._index32(m, index, 5)
    assert copy.dtype == np.int32 and np.array_equal(copy, index)
    assert jit._index32(m, index, 5) is copy
    assert jit._index32(m, np.arange(5), 5) is None     # another array


def _made_lags(monkeypatch) -> list:
    """The arrays of ``UniformLag``s made during a test (a spy on ``__call__``)."""
    from proto_ref import runtime

    made = []
    inner = runtime.UniformLag.__call__

    def call(self):
        fresh = self.made is None
        got = inner(self)
        if fresh:
            made.append(got)
        return got
    monkeypatch.setattr(runtime.UniformLag, "__call__", call)
    return made


@needs_numba
@pytest.mark.parametrize("text", [LAGGED, LAG_ALONE])
def test_a_uniform_lag_read_only_by_kernels_is_never_made(monkeypatch, text):
    """A synchronous blackboard's lag (``Kernel._same_age``, a ``UniformLag``)
    read only by kernels on a large batch is their one value: the array is
    never made, and the runs are the interpreter's."""
    monkeypatch.setattr(topology.block_bounds, "__defaults__", (60,))   # many blocks
    monkeypatch.setattr(jit.AutoMachine, "min_edges", 0)
    monkeypatch.setattr(jit, "LEAN_EDGES", 0)
    lazy = []
    inner = jit.hood_lag

    def spy(m, hood, impl):
        got = inner(m, hood, impl)
        lazy.append(type(got).__name__)
        return got
    monkeypatch.setattr(jit, "hood_lag", spy)
    made = _made_lags(monkeypatch)

    def run(b):
        made.clear()
        return engine.run(parse(text), make_medium(60, 2), rounds=4, platform="ideal",
                          rng=np.random.default_rng(1), backend=b)
    assert_same_runs(lambda: run("interp"), lambda: run("auto"))    # (in this order)
    assert lazy and set(lazy) == {"UniformLag"} and made == []


@needs_numba
@pytest.mark.parametrize("text", [LAGGED, LAG_ALONE])
def test_a_uniform_lag_a_fallback_reads_is_the_eager_array(monkeypatch, text):
    """Where a round's operands are refused (``rt_jit_ready`` says no, every
    other call) the fused numpy code makes the lazy lag: the same array the
    hood gives, and the interpreter's runs."""
    monkeypatch.setattr(topology.block_bounds, "__defaults__", (60,))
    monkeypatch.setattr(jit.AutoMachine, "min_edges", 0)
    monkeypatch.setattr(jit, "LEAN_EDGES", 0)
    calls = []
    inner = jit._jit_ready

    def sometimes(m, fields, locals_):
        calls.append(m)
        return len(calls) % 2 == 0 and inner(m, fields, locals_)
    monkeypatch.setattr(jit, "_jit_ready", sometimes)
    seen = []
    made_by = jit.lag_made

    def made(f):
        got = made_by(f)
        seen.append((f, got))
        return got
    monkeypatch.setattr(jit, "lag_made", made)
    _interp_and_auto_alike(text, make_medium(60, 2), rounds=4, seed=1)
    lazies = [(f, got) for f, got in seen if type(f).__name__ == "UniformLag"]
    assert lazies and all(got is f() and not got.flags.writeable for f, got in lazies)


def test_a_uniform_lag_is_the_eager_array():
    """``Kernel._same_age``'s lag, made when read (through a hood or a block's
    part), holds the bits of the array it replaced: ``age`` everywhere but
    the self edges' 0.0; a block's is a view of the batch's."""
    from proto_ref.kernel.kernel import Kernel, _lag_part
    from proto_ref.runtime import UniformLag

    indptr = np.array([0, 3, 5, 9])
    dst = np.array([0, 1, 2, 0, 1, 0, 1, 2, 2])
    topo = topology.Topology.of_csr(np.arange(3), indptr, np.repeat(np.arange(3), np.diff(indptr)),
                                    dst)
    lag = Kernel._same_age(topo, 0.25)
    assert type(lag) is UniformLag and lag.made is None
    assert Kernel._same_age(topo, 0.25) is lag       # (one object while the age is)
    sub = topo.block(1, 3)
    part = _lag_part(sub, lag)
    assert _lag_part(sub, lag) is part and part.made is None
    hood = sub.hood(None, part, None)
    assert hood.lag_lazy is part and lag.made is None
    eager = np.full(9, 0.25)
    eager[topo.self_idx] = 0.0
    got = hood.lag                       # (a read makes the batch's array, then the part)
    assert hood.lag_lazy is None and got is part()
    assert np.array_equal(lag(), eager) and not lag().flags.writeable
    assert np.array_equal(got, eager[3:]) and got.base is lag()


@needs_numba
@pytest.mark.parametrize("text", [TWICE, "(distance-to (< (1st (coord)) 0.4))", LAGGED])
def test_a_first_rounds_nbr_is_a_board_of_nobody(monkeypatch, text):
    """Before anyone posted a slot (a first round) its nbr is lent as a board
    none of whose rows is valid (``_BoardReader.absent``): not gathered, and
    the same runs as the interpreter's."""
    monkeypatch.setattr(topology.block_bounds, "__defaults__", (60,))
    monkeypatch.setattr(jit.AutoMachine, "min_edges", 0)
    monkeypatch.setattr(jit, "SAME_ROWS", 0)
    lent = []
    inner = jit.nbr_board

    def spy(m, inp, slot, value, first_slot=None, first=None, first_k=None):
        got = inner(m, inp, slot, value, first_slot, first, first_k)
        if type(got[0]) is jit._Board and not got[0].valid.any():
            lent.append((got[0], first))
        return got
    monkeypatch.setattr(jit, "nbr_board", spy)
    _interp_and_auto_alike(text, make_medium(60, 2), rounds=3, seed=1)
    assert lent and all(not b.column.any() and not b.column.flags.writeable for b, _ in lent)
    # (a second nbr of the value, nobody posted either: the first's board)
    assert all(b is first for b, first in lent if type(first) is jit._Board)


def test_a_blocks_observer_rows_are_made_when_read():
    """A block's ``src`` (its part of the batch's, renumbered) is made when
    first read, through the block or a hood of it, once, with the values the
    eager slice had."""
    indptr = np.array([0, 3, 5, 9])
    src = np.repeat(np.arange(3), np.diff(indptr))
    topo = topology.Topology.of_csr(np.arange(3), indptr, src,
                                    np.array([0, 1, 2, 0, 1, 0, 1, 2, 2]))
    sub = topo.block(1, 3)
    assert sub._src is None
    hood = sub.hood(None, None, None)
    assert sub._src is None and hood._src is None
    got = hood.src
    assert np.array_equal(got, src[3:] - 1) and sub.src is got
    assert topo.block(2, 3).hood(None, None, None).src.tolist() == [0, 0, 0, 0]


ALONE = X + ("(tup (min-hood (/ (nbr z) (nbr z))) (max-hood (- (nbr z))) (all-hood (> (nbr x) -1))"
             " (any-hood+ (< (nbr x) 9)) (max-hood (< (+ (nbr x) (nbr-lag)) 9))))")


@needs_numba
@pytest.mark.parametrize("text", [ALONE, NANS, CHAINED, SCOPED, LAG_ALONE,
                                  "(distance-to (< (1st (coord)) 0.4))"])
def test_a_first_round_kernel_over_the_self_edges_is_the_interpreter(monkeypatch, text):
    """A call all of whose regions read a board nobody posted runs over the
    self edges alone (``_self_only``), a zero's or a nan's row refolded as
    the batch's row would be (``refold_alone``: a nan's sign is numpy's):
    the interpreter's runs, in blocks, over chunks, singly and grouped."""
    monkeypatch.setattr(topology.block_bounds, "__defaults__", (60,))
    monkeypatch.setattr(jit, "GROUP_ROWS", 7)
    monkeypatch.setattr(jit.AutoMachine, "min_edges", 0)
    alone = []
    inner = jit._self_only

    def spy(m, field_lists):
        got = inner(m, field_lists)
        alone.append(got is not None)
        return got
    monkeypatch.setattr(jit, "_self_only", spy)
    _interp_and_auto_alike(text, make_medium(50, 4), rounds=3, seed=2)
    assert any(alone) and not all(alone)    # (the first round's, not the later ones)


BOARDS = X + ("(tup (min-hood+ (nbr x)) (max-hood (* (nbr x) -1)) (any-hood (> (nbr x) 0.5)) "
              "(all-hood+ (< (nbr x) 0.9))))")


@needs_numba
@pytest.mark.parametrize("text", ["(distance-to (< (1st (coord)) 0.4))", BOARDS, NANS])
def test_hinted_lean_kernels_give_the_unhinted_bits(monkeypatch, text):
    """The lean kernels with their board reads hinted ahead (``GROUP_AHEAD``;
    3 edges, so the hint's index is clamped near each index's end) give the
    runs of the unhinted ones: every kind of fold, nans and zeros refolded."""
    monkeypatch.setattr(topology.block_bounds, "__defaults__", (60,))   # many blocks
    monkeypatch.setattr(jit.AutoMachine, "min_edges", 0)
    monkeypatch.setattr(jit, "LEAN_EDGES", 0)
    sources = []
    inner = jit.load_kernel

    def load(source):
        sources.append(source)
        return inner(source)
    monkeypatch.setattr(jit, "load_kernel", load)

    def run(ahead):
        monkeypatch.setattr(jit, "GROUP_AHEAD", ahead)
        return engine.run(parse(text), make_medium(60, 2), rounds=5, platform="ideal",
                          rng=np.random.default_rng(1), backend="auto")
    assert_same_runs(lambda: run(0), lambda: run(3))
    assert any("_hint(c0, np.int64(x0[min(e + 3, hx0)]))" in s for s in sources)
