"""Summaries over nans and signed zeros: every backend's bits are the
interpreter's (the sign of a nan, which zero a min/max keeps, rows with
every neighbour a nan, rows with no neighbour).

The interpreter reduces with numpy's ``reduceat``, whose SIMD lanes return
the positive quiet nan when they meet any nan (while the scalar tail keeps
the one it meets) and keep the later of equal zeros; x86 division 0/0 is
the negative nan. The medium is hand-made so that rows of every length
meet: a cluster of 24 (rows long enough for the lanes and a tail), pairs,
a line of three and a device alone.
"""

from __future__ import annotations

import numpy as np
import pytest

from proto_ref.compiler.api import compile_program
from proto_ref.language.loader import parse
from proto_ref.semantics.medium import Medium
from proto_ref.vm import ideal
from proto_ref.vm.backends import available, make_machine

OTHERS = [b for b in available() if b != "interp"]


def _medium():
    rng = np.random.default_rng(11)
    cluster = rng.uniform(0.0, 0.3, (24, 2))
    pairs = np.array([[2.0, 0.0], [2.05, 0.0], [2.0, 2.0], [2.0, 2.05]])
    line = np.array([[0.0, 3.0], [0.3, 3.0], [0.6, 3.0]])
    alone = np.array([[5.0, 5.0]])
    return Medium.from_points(np.vstack([cluster, pairs, line, alone]), 0.32, period=1.0)


# x: per device a negative nan (0/0 on x86), a positive nan, -0.0, 0.0 or a
# number, chosen by id so that every row mixes them differently
_X = ("(let ((x (let ((k (mod (mid) 5))) (if (= k 0) (/ 0 0) (if (= k 1) (- (/ 0 0)) "
      "(if (= k 2) (- 0) (if (= k 3) 0 (- (mid) 10)))))))) {})")
_Z = "(let ((x (if (= (mod (mid) 2) 0) (- 0) 0))) {})"        # zeros of both signs
# only nans: a row of two or more is the positive nan (the lanes start from
# its first), the device alone (id 31) keeps its negative one
_N = "(let ((x (if (= (mod (mid) 2) 1) (/ 0 0) (- (/ 0 0))))) {})"
_BODY = ("(tup (max-hood (nbr x)) (min-hood (nbr x)) (max-hood+ (nbr x)) (min-hood+ (nbr x)) "
         "(max-hood (+ (nbr x) 0)) (min-hood (* (nbr x) 1)) (any-hood (nbr x)) "
         "(all-hood+ (nbr x)) (sum-hood (nbr x)) (max-hood (< (nbr x) 0)))")
PROGRAMS = [
    _X.format(_BODY), _Z.format(_BODY), _N.format(_BODY),
    # the elementwise max/min of equal zeros (numpy keeps the second) and nans
    _Z.format("(tup (max-hood (max (nbr x) (- (nbr x)))) (min-hood (min (- (nbr x)) (nbr x))) "
              "(max-hood (max (nbr x) 0)) (min-hood+ (min 0 (nbr x))))"),
    _X.format("(tup (max-hood (max (nbr x) (- (nbr x)))) (min-hood (min (nbr x) x)))"),
    # rows of absent neighbours (a branch) and of none (min-hood+ alone)
    _X.format("(if (< (mod (mid) 3) 1) (tup (max-hood (nbr x)) (min-hood+ (nbr x))) "
              "(tup 0 0))"),
]


def _bits(v):
    if isinstance(v, tuple):
        return [b for x in v for b in _bits(x)]
    return [np.asarray(v, dtype=np.float64).view(np.uint64)]


def _run(text, backend):
    return ideal.run(parse(text), _medium(), rounds=3, rng=np.random.default_rng(2),
                     backend=backend)


@pytest.mark.parametrize("backend", OTHERS)
@pytest.mark.parametrize("text", PROGRAMS, ids=["mixed", "zeros", "nans", "max-of-zeros",
                                                 "max-of-nans", "restricted"])
def test_nan_and_zero_bits_are_the_interpreters(text, backend):
    ref, got = _run(text, "interp"), _run(text, backend)
    assert got.info["machine"].fallbacks == 0
    for k, (a, b) in enumerate(zip(ref.rounds, got.rounds)):
        for j, (x, y) in enumerate(zip(_bits(a.value), _bits(b.value))):
            bad = np.flatnonzero(x != y)
            assert bad.size == 0, (f"round {k} leaf {j} devices {bad[:6]}: "
                                   f"{[hex(v) for v in x[bad[:3]]]} vs {[hex(v) for v in y[bad[:3]]]}")


def test_the_programs_meet_what_they_are_for():
    """The interpreter's own results hold both nans, both zeros, and a row
    whose lanes made the positive nan out of negative ones (so the tests
    above can fail)."""
    first = _bits(_run(PROGRAMS[0], "interp").rounds[-1].value)
    mx = first[0]
    assert (mx == 0x7FF8000000000000).any() and (mx == 0xFFF8000000000000).any()
    only_nans = _bits(_run(PROGRAMS[2], "interp").rounds[-1].value)[0]
    assert {0x7FF8000000000000, 0xFFF8000000000000} <= set(only_nans.tolist())
    zeros = _bits(_run(PROGRAMS[1], "interp").rounds[-1].value)[0]
    assert {0, 0x8000000000000000} <= set(zeros.tolist())


@pytest.mark.skipif("numba" not in available(), reason="numba not installed")
def test_the_float_folds_are_compiled():
    """On numba the min/max-hoods of these programs are kernels (not the
    fused numpy code), where numpy follows the kernels' max/min rule."""
    from proto_ref.vm.backends.jit import _Lazy, _LazyGroup, numpy_rules

    m = make_machine(compile_program(parse(PROGRAMS[0])), backend="numba")
    assert m.covered
    # every summary but sum-hood's (fused numpy: pairwise summation), alone
    # or in a group kernel
    held = list(m._fn.__globals__.values())
    compiled = (sum(isinstance(o, _Lazy) for o in held)
                + sum(len(o.regions) for o in held if isinstance(o, _LazyGroup)))
    assert compiled == (9 if numpy_rules() else 0)
