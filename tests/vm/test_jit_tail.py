"""The numba backend's pointwise tails (``jit_tail``) give the numpy code's
bits: nans of both signs, infinities, zeros of both signs, denormals,
literals for operands, constant mux tests; operands the kernel does not
take (a bool column, a strided or short one, a 0-d value, another tuple
structure) leave the round to the numpy code.

The devices read two user sensors whose values are chosen by row, so that
every awkward float meets every other in the tails' operations."""

from __future__ import annotations

import numpy as np
import pytest

from proto_ref.compiler.api import compile_program
from proto_ref.language.loader import parse
from proto_ref.space.sensors import Environment
from proto_ref.vm import ideal
from proto_ref.vm.backends import available, make_machine

from .helpers import make_medium

OTHERS = [b for b in available() if b != "interp"]
needs_numba = pytest.mark.skipif("numba" not in available(), reason="numba not installed")

NAN = np.float64(np.nan)
# no nan in any result (infinities from the operations: 1/0, overflow, the
# literals): the kernel's own bits are kept
FINITE = np.array([-0.0, 0.0, 1.5, -2.0, 5e-324, 1e308, 3.0, -1e-300, 7.25, -1e308])
# nans of both signs and infinities in: rounds whose results hold a nan run
# the numpy code
AWKWARD = np.concatenate([FINITE, [NAN, -NAN, np.inf, -np.inf]])

_OPS = ("(tup (+ x y) (- x y 2) (* x y 0.1) (/ x (+ y 1) 7) (/ x) (- x) (max x y) (min x (- 0)) "
        "(max y x 0) (< x y) (<= x 0) (>= y x) (= x (- 0)) (not x) (abs x) (neg y) "
        "(muxand x y) (muxor x 0) (xor x y) (is-zero y) (is-neg x) (is-pos x) "
        "(mux (< x y) (tup (+ x 1) x) (tup y (- y))) (mux 1 x y) (mux 0 (* x 3) y) "
        "(mux x (inf) (- (inf))) (1st (tup (+ x y 1e308 1e308) y)) (elt (tup y (- x)) 1))")
PROGRAM = f"(let ((x (sense 2)) (y (sense 3))) {_OPS})"


def _env(values):
    n = values.shape[0]
    # (y a permutation of x's values, 3 coprime to their count: each value of y,
    # the nans included, meets a different x)
    return (Environment().set("sense", lambda pos: np.resize(values, pos.shape[0]), 2)
            .set("sense", lambda pos: np.resize(values[np.arange(n) * 3 % n],
                                                pos.shape[0]), 3))


def _bits(v):
    if isinstance(v, tuple):
        return [b for x in v for b in _bits(x)]
    return [np.asarray(v, dtype=np.float64).view(np.uint64)]


def _run(values, backend, text=PROGRAM):
    return ideal.run(parse(text), make_medium(36, 3), rounds=3, environment=_env(values),
                     rng=np.random.default_rng(4), backend=backend)


def _tails(trace):
    from proto_ref.vm.backends.jit_tail import LazyTail

    m = trace.info["machine"]
    return [v for v in m._fn.__globals__.values() if isinstance(v, LazyTail)]


def _assert_same_bits(ref, got):
    assert got.info["machine"].fallbacks == 0
    for k, (a, b) in enumerate(zip(ref.rounds, got.rounds)):
        for j, (x, y) in enumerate(zip(_bits(a.value), _bits(b.value))):
            bad = np.flatnonzero(x != y)
            want, got_ = [hex(v) for v in x[bad[:3]]], [hex(v) for v in y[bad[:3]]]
            assert bad.size == 0, f"round {k} leaf {j} devices {bad[:6]}: {want} vs {got_}"


@pytest.mark.parametrize("backend", [b for b in OTHERS if b != "fused"])
@pytest.mark.parametrize("values", [FINITE, AWKWARD], ids=["finite", "nans"])
def test_tail_bits_are_the_numpy_codes(values, backend):
    """The kernel's bits are those of the fused numpy code it replaces."""
    _assert_same_bits(_run(values, "fused"), _run(values, backend))


@pytest.mark.parametrize("backend", OTHERS)
@pytest.mark.parametrize("values", [FINITE, AWKWARD], ids=["finite", "nans"])
def test_tail_bits_are_the_interpreters(values, backend):
    """... and the interpreter's, nans included: a number minus a nan keeps
    the nan's sign on every engine (the table subtracts, as numpy does, not
    adds the negation, which flips it)."""
    _assert_same_bits(_run(values, "interp"), _run(values, backend))


@needs_numba
def test_the_tail_is_one_kernel_and_runs():
    """On numba the program's operations are one tail, whose kernel gives the
    rounds without a nan and leaves those with one to numpy."""
    finite, nans = _run(FINITE, "numba"), _run(AWKWARD, "numba")
    (t,), (u,) = _tails(finite), _tails(nans)
    assert t.calls == 3 and u.calls == 0
    src = finite.info["machine"].fused_source
    assert "rt.mux(" not in src.split("if _o_t")[0]      # (none before the tail's call)
    # and the interpreter's nans are of both signs (the test above can fail)
    leaves = _bits(_run(AWKWARD, "interp").rounds[-1].value)
    seen = {int(b) for leaf in leaves for b in leaf}
    assert {0x7FF8000000000000, 0xFFF8000000000000} <= seen


@needs_numba
def test_operands_the_kernel_does_not_take():
    from proto_ref.vm.backends.jit_tail import tail_args

    class M:
        use_jit, n = True, 4

    col = np.arange(4.0)
    flags = np.array([True, False, True, False])
    got = tail_args(M, (col, flags), (True, True))
    assert got[0] is col and got[1].dtype == np.float64 and list(got[1]) == [1, 0, 1, 0]
    strided = np.arange(8.0)[::2]
    assert tail_args(M, (strided,), (True,))[0].flags.c_contiguous
    # a 0-d value, a short column, an int column, a tuple where a column is
    # asked and a column where a tuple is: the numpy code
    for v, s in ((np.array(2.0), True), (col[:3], True), (np.arange(4), True),
                 ((col, col), True), (col, (True, True)), ((col,), (True, True))):
        assert tail_args(M, (v,), (s,)) is None
    # a leaf only handed on is not asked to be a column
    assert tail_args(M, ((col, "anything"),), ((True, False),)) == [col]
    M.use_jit = False
    assert tail_args(M, (col,), (True,)) is None


@needs_numba
def test_a_value_handed_on_is_the_operand_itself():
    """``(tup x (+ x 1))``: the first leaf of the tail's result is ``x``'s
    array (as numpy's code hands it on), a literal handed on the literal's."""
    text = "(let ((x (sense 2))) (tup x 5 (+ x 1) (* x 2)))"
    m = make_machine(compile_program(parse(text)), backend="numba")
    src = m.fused_source
    assert "_o_t" in src
    got = _run(FINITE, "numba", text)
    ref = _run(FINITE, "fused", text)
    for a, b in zip(_bits(ref.rounds[-1].value), _bits(got.rounds[-1].value)):
        assert np.array_equal(a, b)
    (t,) = _tails(got)
    assert t.calls == 3


@pytest.mark.parametrize("backend", OTHERS)
def test_a_tuple_state_through_the_tail(backend):
    """A feedback's pair read by the tail's ``elt``s (an operand of the
    inferred structure, tested leaf by leaf) gives the interpreter's bits."""
    text = ("(let ((x (sense 2))) (rep (tup d v) (tup 0 1) "
            "(mux (< d 50) (tup (+ d (max x 1) v) (* v 2)) (tup (- d 1) (/ v 2)))))")
    _assert_same_bits(_run(FINITE, "interp", text), _run(FINITE, backend, text))
    if backend == "numba":
        (t,) = _tails(_run(FINITE, backend, text))
        assert t.calls == 3 and any(s is not True for s in t.spec)


@pytest.mark.parametrize("backend", OTHERS)
def test_an_operand_of_another_shape_raises_the_interpreters_error(backend):
    """A sensor that reads a pair where the tail expects a number: the
    round's numpy code raises, and the machine the interpreter's located error."""
    from proto_ref.language.errors import ProtoError

    text = "(let ((x (sense 2))) (tup (+ (* x 2) 1) (- x 3)))"
    env = Environment().set("sense", (1.0, 2.0), 2)

    def outcome(b):
        try:
            ideal.run(parse(text), make_medium(12, 3), rounds=2, environment=env,
                      rng=np.random.default_rng(4), backend=b)
        except ProtoError as e:
            return type(e), str(e)
        return None
    ref = outcome("interp")
    assert ref is not None and outcome(backend) == ref


@pytest.mark.parametrize("backend", OTHERS)
def test_tails_inside_restrictions(backend):
    """A tail in each branch of an ``if`` (closed where the branch ends, run
    only where some device entered it): the interpreter's bits."""
    # (a summary in each branch: the compiler keeps the restriction, no mux)
    text = ("(let ((x (sense 2)) (y (sense 3))) (if (< x 1) "
            "(tup (+ x y 1) (+ x (max (min-hood+ (nbr y)) 2)) (- y 1)) "
            "(tup (- x y) (/ (max-hood (nbr x)) (+ x 3)) (* y 2))))")
    _assert_same_bits(_run(FINITE, "interp", text), _run(FINITE, backend, text))
    _assert_same_bits(_run(AWKWARD, "fused", text), _run(AWKWARD, backend, text))
    if backend == "numba":
        run = _run(FINITE, backend, text)
        assert "rt.restrict(" in run.info["machine"].fused_source
        tails = _tails(run)
        assert len(tails) == 2 and all(t.calls == 3 for t in tails)


@pytest.mark.parametrize("backend", [b for b in OTHERS if b != "fused"])
def test_nan_literals(backend):
    """A nan literal (its payload not written in source) is an operand; a
    pair literal holding one keeps its shape (the state it starts)."""
    for text in ("(let ((x (sense 2))) (tup (+ x (/ 0 0)) (* x 2) (- x (- (/ 0 0)))))",
                 "(let ((x (sense 2))) (rep (tup a b) (tup (/ 0 0) 1) "
                 "(mux (< x 0) (tup (+ a x) (* b 2)) (tup (- a) (+ b x)))))"):
        _assert_same_bits(_run(AWKWARD, "fused", text), _run(AWKWARD, backend, text))
    if backend == "numba":
        (t,) = _tails(_run(FINITE, backend, text))
        assert t.spec == ((True, True), True)
