"""Differential property over MIXED shapes: the two engines are one semantics.

The typed generators of ``strategies.py`` only build well-shaped programs;
the disagreements found by hand (issue 16) were all in shapes they never
produce: tuples of unequal lengths, constant tests (which the compiler
folds), scalars where vectors are expected, nested tuples with symbols.
This generator is deliberately untyped: it combines such values under
mux/if, arithmetic, tuple access, let, nbr summaries and feedback, and
requires the reference (``evaluate(engine="reference")``) and the compiled
path (``engine="vm"`` on the ideal platform) to give the same value on every
device, or both to refuse with the same located ``ProtoError`` class.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import proto_ref
from proto_ref.language.errors import ProtoError

from .strategies import budget

CONSTS = ("0", "1", "2.5", "-1")
TESTS = ("0", "1", "(sense 1)", "(< (1st (coord)) 0)", "(> (mid) 1)")
LEAVES = CONSTS + ("'a", "'b", "(coord)", "(tup)", "(mid)", "(tup 1 'a)",
                   "(tup (tup 2 'b) 3)", "(tup 1 2 3)", "(tup 5)")


@st.composite
def mixed(draw, depth: int = 3, scope: tuple = ()):
    """An untyped expression: any shape may meet any other."""
    if depth <= 0 or draw(st.integers(0, 4)) == 0:
        return draw(st.sampled_from(LEAVES + scope))
    sub = lambda: draw(mixed(depth - 1, scope))  # noqa: E731
    kind = draw(st.sampled_from(("mux", "if", "if", "arith", "tup", "elt", "let", "hood",
                                 "rep", "not", "vlen")))
    if kind in ("mux", "if"):
        test = draw(st.sampled_from(TESTS)) if draw(st.booleans()) else sub()
        return f"({kind} {test} {sub()} {sub()})"
    if kind == "arith":
        op = draw(st.sampled_from(("+", "-", "*", "max")))
        return f"({op} {sub()} {sub()})"
    if kind == "tup":
        return "(tup " + " ".join(sub() for _ in range(draw(st.integers(0, 3)))) + ")"
    if kind == "elt":
        return f"(elt {sub()} {draw(st.sampled_from(('0', '1', '2', '(mid)', '(- (mid) 2)')))})"
    if kind == "let":
        name = f"v{depth}"
        body = draw(mixed(depth - 1, scope + (name,)))
        return f"(let (({name} {sub()})) {body})"
    if kind == "hood":
        return f"(min-hood (nbr {sub()}))"
    if kind == "rep":
        name = f"r{depth}"
        return f"(rep {name} {sub()} {draw(mixed(depth - 1, scope + (name,)))})"
    return f"({kind} {sub()})"


def outcome(text: str, engine: str):
    """The program's value per device, or (error class, located?)."""
    try:
        return proto_ref.evaluate(text, engine=engine, platform="ideal", devices=4, rounds=3,
                                  seed=7, radius=60.0)
    except ProtoError as e:
        return (type(e).__name__, e.span is not None and e.span.line > 0)


def _same(a, b) -> bool:
    if isinstance(a, tuple) or isinstance(b, tuple):
        return a == b
    fa = np.asarray(_leaves(a), dtype=float)
    fb = np.asarray(_leaves(b), dtype=float)
    return _shape(a) == _shape(b) and bool(np.all((fa == fb) | (np.isnan(fa) & np.isnan(fb))))


def _leaves(v):
    if isinstance(v, list):
        return [x for e in v for x in _leaves(e)]
    return [v]


def _shape(v):
    return [_shape(e) for e in v] if isinstance(v, list) else "s"


@budget(60)
@given(mixed())
def test_engines_agree_on_mixed_shapes(text):
    ref, vm = outcome(text, "reference"), outcome(text, "vm")
    assert _same(ref, vm), (f"engines disagree on {text}\n  reference: {ref}\n  vm: {vm}\n"
                            f"  reproduce: proto-ref eval -n 4 --rounds 3 --seed 7 "
                            f"--radius 60 '{text}' (with and without --engine vm)")
    if isinstance(ref, tuple):
        assert ref[1], f"{text}: the error has no location ({ref[0]})"
