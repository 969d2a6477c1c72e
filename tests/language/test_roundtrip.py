"""Printing a core program and reading it back gives the same core program."""

import math
from functools import lru_cache

from hypothesis import given, settings, target
from hypothesis import strategies as st

from proto_ref.language.core import (Call, Def, Lambda, Let, Lit, Nbr, Prim, Program, Rep,
                                     Restrict, Symbol, Var, to_proto, walk, pretty)
from proto_ref.language.loader import parse

NAMES = ("x", "y", "z", "mid", "e")   # "mid" and "e" check that locals shadow


def _numbers():
    return st.one_of(st.integers(-1000, 1000).map(float),
                     st.floats(allow_nan=False, width=64),
                     st.sampled_from([math.inf, -math.inf, 0.5, -2.5, 1e-3]))


def _lits():
    return st.one_of(_numbers().map(Lit),
                     st.sampled_from(["stop", "go", "x"]).map(lambda s: Lit(Symbol(s))))


def exprs(scope: tuple, depth: int, in_nbr: bool):
    """Core trees with free variables only from ``scope`` (memoised: each
    (scope, depth, in_nbr) strategy is built once)."""
    return _exprs(tuple(sorted(set(scope))), depth, in_nbr)


@lru_cache(maxsize=None)
def _exprs(scope: tuple, depth: int, in_nbr: bool):
    leaves = [_lits()]
    if scope:
        leaves.append(st.sampled_from(scope).map(Var))
    if depth <= 0:
        return st.one_of(*leaves)

    def sub():
        return exprs(scope, depth - 1, in_nbr)

    names = st.sampled_from(NAMES)
    forms = [
        st.lists(sub(), min_size=1, max_size=3).map(lambda a: Prim("+", tuple(a))),
        st.tuples(sub(), sub()).map(lambda a: Prim("-", a)),
        st.tuples(sub(), sub(), sub()).map(lambda a: Prim("mux", a)),
        sub().map(lambda a: Prim("min-hood", (a,))),
        st.tuples(sub(), sub()).map(lambda a: Restrict(*a)),
        names.flatmap(lambda n: st.tuples(sub(), exprs(scope + (n,), depth - 1, in_nbr))
                      .map(lambda a: Let(((n, a[0]),), a[1]))),
        names.flatmap(lambda n: st.tuples(sub(), exprs(scope + (n,), depth - 1, in_nbr))
                      .map(lambda a: Rep(n, a[0], a[1]))),
        names.flatmap(lambda n: st.tuples(exprs(scope + (n,), depth - 1, in_nbr), sub())
                      .map(lambda a: Call(Lambda((n,), a[0]), (a[1],)))),
    ]
    if not in_nbr:
        forms.append(exprs(scope, depth - 1, True).map(Nbr))
    return st.one_of(*leaves, *forms)


def _size(e) -> int:
    return sum(1 for _ in walk(e))


@settings(max_examples=60)
@given(exprs((), 4, False))
def test_parse_of_to_proto_is_the_identity(e):
    target(float(_size(e)))
    assert parse(to_proto(e)).main == e


@settings(max_examples=30)
@given(exprs((), 3, False))
def test_pretty_printing_reads_back_too(e):
    assert parse(pretty(e, width=30)).main == e


@settings(max_examples=50)
@given(exprs(("a", "b"), 3, False), exprs((), 3, False))
def test_programs_with_defs_round_trip(body, arg):
    p = Program((Def("f", ("a", "b"), body),), Call(Var("f"), (Lit(1.0), arg)))
    q = parse(to_proto(p))
    assert (q.defs, q.main) == (p.defs, p.main)
