"""Every special form's expansion to the core, and the errors of bad forms."""

import math

import pytest

from proto_ref.language import core
from proto_ref.language.core import (Call, Def, Lambda, Let, Lit, Nbr, Prim, Rep, Restrict,
                                     Symbol, Var)
from proto_ref.language.errors import (NO_SPAN, ProtoArityError, ProtoFormError,
                                       ProtoNameError, ProtoTypeError)
from proto_ref.language.loader import parse


def main(text):
    return parse(text).main


def P(op, *args):
    return Prim(op, tuple(args))


def L(v):
    return Lit(float(v)) if not isinstance(v, (Symbol, tuple)) else Lit(v)


def V(n):
    return Var(n)


def IF(g, test, a, b):
    return Let(((g, test),), P("mux", V(g), Restrict(V(g), a), Restrict(P("not", V(g)), b)))


# ---------------------------------------------------------------------------
# literals, names, primitives

def test_literals_and_constants():
    assert main("3") == L(3)
    assert main("#t") == L(1) and main("#f") == L(0)
    assert main("'stop") == Lit(Symbol("stop"))
    assert main("(quote stop)") == Lit(Symbol("stop"))
    assert main("pi") == Lit(math.pi) and main("(pi)") == Lit(math.pi)
    assert main("(e)") == Lit(math.e) and main("(inf)") == Lit(math.inf)
    assert main("-inf") == Lit(-math.inf)
    assert math.isnan(main("nan").value)


def test_primitive_calls_resolve_aliases_to_canonical_names():
    assert main("(+ 1 2)") == P("+", L(1), L(2))
    assert main("(tuple 1 2)") == P("tup", L(1), L(2))
    assert main("(nbr-bearing)") == P("nbr-angle")


def test_id_is_the_device_id_or_identity():
    assert main("(id)") == P("mid")
    assert main("(id 3)") == L(3)


def test_locals_shadow_primitives_and_constants():
    # the paper's elect-leader binds `mid` and a parameter named `id`
    assert main("(let ((e 2) (mid 3)) (+ e mid))") == Let((("e", L(2)), ("mid", L(3))),
                                                          P("+", V("e"), V("mid")))


def test_primitive_as_a_value_is_eta_expanded():
    assert main("(fold + 0 (tup 1 2))") == P(
        "fold", Lambda(("_a1", "_a2"), P("+", V("_a1"), V("_a2"))), L(0), P("tup", L(1), L(2)))
    assert main("(map neg (tup 1))") == P("map", Lambda(("_a1",), P("neg", V("_a1"))),
                                          P("tup", L(1)))


# ---------------------------------------------------------------------------
# restriction and choice

def test_if_is_let_mux_of_two_restrictions():
    assert main("(if (> 1 2) 3 4)") == IF("_c1", P(">", L(1), L(2)), L(3), L(4))
    assert main("(where 1 3 4)") == IF("_c1", L(1), L(3), L(4))


def test_and_or_short_circuit_by_restriction():
    assert main("(and 1 0)") == IF("_c1", L(1), L(0), L(0))
    assert main("(or 1 0)") == IF("_c1", L(1), L(1), L(0))
    assert main("(and 1 0 1)") == IF("_c1", L(1), IF("_c2", L(0), L(1), L(0)), L(0))
    assert main("(and)") == L(1) and main("(or)") == L(0) and main("(and 5)") == L(5)


def test_muxand_and_mux_are_plain_primitives():
    assert main("(muxand 1 0)") == P("muxand", L(1), L(0))
    assert main("(mux 1 2 3)") == P("mux", L(1), L(2), L(3))


def test_case_with_symbol_keys_and_last_clause_as_default():
    got = main("(case 'go (go 1) (stop 2))")
    assert got == Let((("_k1", Lit(Symbol("go"))),),
                      IF("_c2", P("=", V("_k1"), Lit(Symbol("go"))), L(1), L(2)))


def test_case_defaults_else_and_final_expression():
    k = ("_k1", L(3))
    assert main("(case 3 (1 10) (else 20))") == Let(
        (k,), IF("_c2", P("=", V("_k1"), L(1)), L(10), L(20)))
    assert main("(case 3 (1 10) 20)") == main("(case 3 (1 10) (default 20))")
    # a final call of a known function is the default, not a clause
    assert main("(case 3 (1 10) (neg 20))") == Let(
        (k,), IF("_c2", P("=", V("_k1"), L(1)), L(10), P("neg", L(20))))
    assert main("(case 3 ('a 10) ((1 2) 20) 30)") == Let((k,), IF(
        "_c2", P("=", V("_k1"), Lit(Symbol("a"))), L(10),
        IF("_c3", P("muxor", P("=", V("_k1"), L(1)), P("=", V("_k1"), L(2))), L(20), L(30))))


def test_select_is_a_pointwise_mux_chain():
    assert main("(select 1 10 20 30)") == Let((("_k1", L(1)),), P(
        "mux", P("=", V("_k1"), L(0)), L(10), P("mux", P("=", V("_k1"), L(1)), L(20), L(30))))


def test_cond_is_an_if_chain():
    assert main("(cond (1 10) (0 20) (else 30))") == IF(
        "_c1", L(1), L(10), IF("_c2", L(0), L(20), L(30)))


def test_restrict_surface_form():
    assert main("(restrict 1 2)") == Restrict(L(1), L(2))


# ---------------------------------------------------------------------------
# binding

def test_let_star_is_one_sequential_let():
    assert main("(let* ((x 1) (y x)) y)") == Let((("x", L(1)), ("y", V("x"))), V("y"))


def test_let_is_parallel():
    assert main("(let ((x 1) (y 2)) x)") == Let((("x", L(1)), ("y", L(2))), V("x"))
    got = main("(let ((x 1)) (let ((x 2) (y x)) y))")
    assert got == Let((("x", L(1)),), Let(
        (("_v1", L(2)), ("_v2", V("x")), ("x", V("_v1")), ("y", V("_v2"))), V("y")))


def test_let_tuple_pattern_binds_elements():
    got = main("(let (((tup a (tup b c)) (tup 1 (tup 2 3)))) (+ a b c))")
    inner = P("elt", V("_p1"), L(1))
    assert got == Let((
        ("_p1", P("tup", L(1), P("tup", L(2), L(3)))),
        ("a", P("elt", V("_p1"), L(0))),
        ("_p2", inner),
        ("b", P("elt", V("_p2"), L(0))),
        ("c", P("elt", V("_p2"), L(1))),
    ), P("+", V("a"), V("b"), V("c")))


def test_several_body_forms_are_an_implicit_all():
    assert main("(let ((x 1)) (red x) (green x))") == Let(
        (("x", L(1)),), P("all", P("red", V("x")), P("green", V("x"))))


def test_fun_and_direct_lambda_call():
    lam = Lambda(("x",), P("+", V("x"), L(1)))
    assert main("((fun (x) (+ x 1)) 3)") == Call(lam, (L(3),))
    assert main("(let ((f (fun (x) (+ x 1)))) (f 3))") == Let((("f", lam),),
                                                              Call(V("f"), (L(3),)))


def test_def_call_and_implicit_all_body():
    p = parse("(def f (x) (red x) (+ x 1)) (f 2)")
    assert p.main == Call(V("f"), (L(2),))
    assert p.defs == (Def("f", ("x",), P("all", P("red", V("x")), P("+", V("x"), L(1)))),)


def test_apply_with_literal_argument_list():
    assert main("(apply + (tup 1 2))") == P("+", L(1), L(2))
    assert main("(def f (a b) (- a b)) (apply f (tup 1 2))") == Call(V("f"), (L(1), L(2)))


def test_defstruct_gives_constructor_and_accessors():
    p = parse("(defstruct pt x y) (pt-y (pt 1 2))")
    assert p.main == Call(V("pt-y"), (Call(V("pt"), (L(1), L(2))),))
    assert p.lookup("pt") == Def("pt", ("x", "y"), P("tup", V("x"), V("y")))
    assert p.lookup("pt-y") == Def("pt-y", ("s",), P("elt", V("s"), L(1)))


def test_null_is_a_primitive():
    assert main("(null 3)") == P("null", L(3))


# ---------------------------------------------------------------------------
# feedback and time

def test_rep_and_rep_with_tuple_pattern():
    assert main("(rep t 0 (+ t (dt)))") == Rep("t", L(0), P("+", V("t"), P("dt")))
    got = main("(rep (tup d v) (tup (inf) 0) (tup (+ d v) v))")
    assert got == Rep("_s1", P("tup", Lit(math.inf), L(0)), Let(
        (("d", P("elt", V("_s1"), L(0))), ("v", P("elt", V("_s1"), L(1)))),
        P("tup", P("+", V("d"), V("v")), V("v"))))


def test_letfed_one_variable():
    assert main("(letfed ((x 0 (+ x 1))) (* x 2))") == Let(
        (("x", Rep("x", L(0), P("+", V("x"), L(1)))),), P("*", V("x"), L(2)))


def test_letfed_several_variables_all_see_previous_values():
    got = main("(letfed ((a 0 (+ b 1)) (b 10 a)) (tup a b))")
    a, b = ("a", P("elt", V("_f1"), L(0))), ("b", P("elt", V("_f1"), L(1)))
    rep = Rep("_f1", P("tup", L(0), L(10)), Let((a, b), P("tup", P("+", V("b"), L(1)), V("a"))))
    assert got == Let((("_f1", rep), a, b), P("tup", V("a"), V("b")))


def test_letfed_tuple_pattern_as_in_the_stoplight():
    got = main("(letfed (((tup l t) (tup 'stop 30) (tup l (- t 1)))) t)")
    bind = (("l", P("elt", V("_f1"), L(0))), ("t", P("elt", V("_f1"), L(1))))
    rep = Rep("_f1", P("tup", Lit(Symbol("stop")), L(30)),
              Let(bind, P("tup", V("l"), P("-", V("t"), L(1)))))
    assert got == Let((("_f1", rep), *bind), V("t"))


def test_delay_pairs_current_and_previous():
    got = main("(delay (dt))")
    assert got == Let((("_d1", P("dt")),), P("2nd", Rep(
        "_s2", P("tup", V("_d1"), V("_d1")), P("tup", V("_d1"), P("1st", V("_s2"))))))
    got = main("(delay (dt) 5)")
    assert got == Let((("_d1", P("dt")), ("_i2", L(5))), P("2nd", Rep(
        "_s3", P("tup", V("_i2"), V("_i2")), P("tup", V("_d1"), P("1st", V("_s3"))))))


def test_time_summaries():
    assert main("(fold-time + 0 (dt))") == Rep("_s1", L(0), P("+", V("_s1"), P("dt")))
    assert main("(all-time 1)") == Rep("_s1", L(1), P("muxand", V("_s1"), L(1)))
    assert main("(any-time 1)") == Rep("_s1", L(0), P("muxor", V("_s1"), L(1)))
    assert main("(max-time (dt))") == Let((("_t1", P("dt")),),
                                          Rep("_s2", V("_t1"), P("max", V("_s2"), V("_t1"))))
    assert main("(min-time (dt))") == Let((("_t1", P("dt")),),
                                          Rep("_s2", V("_t1"), P("min", V("_s2"), V("_t1"))))
    assert main("(int-time 2)") == Rep("_s1", L(0), P("+", V("_s1"), P("*", P("dt"), L(2))))
    assert main("(once (dt))") == Rep("_s1", P("dt"), V("_s1"))
    assert main("(fold-time (fun (a b) (+ a b)) 0 1)") == Rep(
        "_s1", L(0), Call(Lambda(("a", "b"), P("+", V("a"), V("b"))), (V("_s1"), L(1))))


# ---------------------------------------------------------------------------
# neighbourhood

def test_nbr_and_summaries():
    assert main("(min-hood (+ (nbr 1) (nbr-range)))") == P(
        "min-hood", P("+", Nbr(L(1)), P("nbr-range")))


def test_fold_hood_takes_the_value_through_nbr():
    lam = Lambda(("_a1", "_a2"), P("+", V("_a1"), V("_a2")))
    assert main("(fold-hood + 0 1)") == P("fold-hood*", lam, L(0), Nbr(L(1)))
    assert main("(fold-hood-plus + (fun (x) x) 1)") == P(
        "fold-hood-plus*", lam, Call(Lambda(("x",), V("x")), (Nbr(L(1)),)))
    assert main("(fold-hood-plus* + (nbr 1))") == P("fold-hood-plus*", lam, Nbr(L(1)))
    assert main("(fold-hood* + 0 (nbr 1))") == P("fold-hood*", lam, L(0), Nbr(L(1)))


# ---------------------------------------------------------------------------
# spans

def test_every_core_node_carries_a_surface_span():
    text = ("(def f (x) (letfed (((tup a b) (tup 0 x) (tup (delay b) (once a)))) "
            "(case a (1 (and a b)) (select b 1 2))))\n(f (fold-hood + 0 (int-time 1)))")
    p = parse(text, filename="s.proto")
    for root in (p.main, *(d.body for d in p.defs)):
        for node in core.walk(root):
            assert node.span != NO_SPAN and node.span.file == "s.proto", node


def test_spans_point_at_the_surface_form():
    p = parse("(+ 1\n   (if 1 2 3))")
    let = p.main.args[1]
    assert (let.span.line, let.span.column, let.span.end_column) == (2, 4, 14)
    assert p.main.args[0].span.column == 4


# ---------------------------------------------------------------------------
# errors

@pytest.mark.parametrize("text,expected", [
    ("(let (x 1) x)", "let expects ((name value) ...) then a body"),
    ("(let ((x 1)))", "let expects ((name value) ...) then a body"),
    ("(let* (x) x)", "let* expects ((name value) ...) then a body"),
    ("(rep x)", "rep expects (rep name init evolve)"),
    ("(rep 3 0 1)", "rep expects (rep name init evolve)"),
    ("(def) 1", "def expects (def name (param ...) body ...)"),
    ("(def f x 1) 1", "def expects (def name (param ...) body ...)"),
    ("(def f (x x) 1) 1", "parameter names must be distinct"),
    ("(if c)", "if expects (if test then else)"),
    ("(letfed ((x 1)) x)", "letfed expects ((name init evolve) ...) then a body"),
    ("(fun x x)", "fun expects (fun (param ...) body ...)"),
    ("(nbr 1 2)", "nbr expects (nbr expression)"),
    ("(delay)", "delay expects"),
    ("(cond (1 2))", "cond needs a final (else expr) clause"),
    ("(case 1)", "case expects"),
    ("(case 1 (1 2 3))", "case clause expects (literal expression)"),
    ("(apply + 3)", "apply needs a literal argument list"),
    ("(let ((x (def f (y) y))) x)", "def is only allowed at the top level"),
    ("()", "empty form () is not an expression"),
    ("(3 4)", "3 is not a function"),
    ("(+ 1 if)", "'if' is a special form, not a value"),
    ("(def f (x) x) (def f (y) y) 1", "'f' is defined twice"),
    ("((+ 1 2) 3)", "only a function can be applied"),
])
def test_malformed_forms(text, expected):
    with pytest.raises(ProtoFormError) as info:
        parse(text)
    assert expected in info.value.message
    assert info.value.span.line >= 1 and info.value.span.column >= 1


@pytest.mark.parametrize("text,expected,col", [
    ("(min-hood 1 2)", "min-hood expects 1 argument, got 2", 1),
    ("(not)", "not expects 1 argument, got 0", 1),
    ("(def f (x) x) (f 1 2)", "function 'f' expects 1 argument, got 2", 15),
    ("((fun (x) x))", "expects 1 argument, got 0", 1),
    ("(let ((g (fun (a b) a))) (g 1))", "function 'g' expects 2 arguments, got 1", 26),
    ("(pi 2)", "pi expects 0 arguments, got 1", 1),
])
def test_wrong_arity(text, expected, col):
    with pytest.raises(ProtoArityError) as info:
        parse(text)
    assert expected in info.value.message and info.value.span.column == col


def test_unknown_name_hints_the_nearest_known_names():
    with pytest.raises(ProtoNameError) as info:
        parse("(mni-hood (nbr 1))")
    e = info.value
    assert "unknown name 'mni-hood'" in e.message and "min-hood" in e.hint
    assert (e.span.line, e.span.column) == (1, 2)
    with pytest.raises(ProtoNameError) as info:
        parse("(let ((speed-x 1)) speedx)")
    assert "speed-x" in info.value.hint


@pytest.mark.parametrize("text", [
    "(min-hood (nbr (+ 1 (min-hood (nbr 2)))))",
    "(def f (x) (min-hood (nbr x))) (min-hood (nbr (f 1)))",
    "(def g (x) (nbr x)) (def f (x) (min-hood (g x))) (min-hood (nbr (f 1)))",
    "(let ((h (fun (x) (min-hood (nbr x))))) (min-hood (nbr (h 1))))",
    "(min-hood (nbr (tup (distance-to (= (mid) 0)) 3)))",
])
def test_nbr_over_a_local_computed_with_nbr_is_accepted(text):
    # The argument of nbr is a local value however it is computed.
    parse(text)


@pytest.mark.parametrize("text,col,named", [
    ("(nbr (nbr 2))", 6, "(nbr 2)"),
    ("(min-hood (nbr (nbr-range)))", 16, "(nbr-range)"),
    ("(min-hood (nbr (+ 1 (nbr 2))))", 16, "(nbr 2)"),
    ("(fold-hood + 0 (nbr 1))", 16, "(nbr 1)"),
])
def test_nbr_of_a_field_is_a_located_error_naming_the_field(text, col, named):
    with pytest.raises(ProtoTypeError) as info:
        parse(text)
    assert f"argument of nbr is a neighbourhood field, {named}" in info.value.message
    assert info.value.span.column == col


def test_nbr_of_a_def_without_nbr_is_fine():
    p = parse("(def f (x) (+ x 1)) (min-hood (nbr (f 1)))")
    assert p.main == P("min-hood", Nbr(Call(V("f"), (L(1),))))


@pytest.mark.parametrize("text,names", [
    ("(def f (x) (f x)) (f 1)", "f (<expr>:1:1) → f"),
    ("(def f (x) (g x)) (def g (x) (f x)) (f 1)", "f (<expr>:1:1) → g (<expr>:1:19) → f"),
    ("(def f (x) (map f x)) 1", "f (<expr>:1:1) → f"),
])
def test_recursion_is_an_error_naming_the_cycle(text, names):
    with pytest.raises(ProtoFormError) as info:
        parse(text)
    assert "recursive" in info.value.message and names in info.value.message


def test_defs_may_use_later_defs():
    p = parse("(def f (x) (g x)) (def g (x) (+ x 1)) (f 1)")
    assert [d.name for d in p.defs] == ["g", "f"]


def test_program_defs_are_the_reachable_ones_in_dependency_order():
    p = parse("(def a () 1) (def b () (a)) (def c () 2) (b)")
    assert [d.name for d in p.defs] == ["a", "b"]
    assert p.main == Call(V("b"))


def test_main_is_the_last_non_definition_form():
    assert parse("1 (def f () 2) (f)").main == Call(V("f"))
    with pytest.raises(ProtoNameError):  # earlier forms are checked too
        parse("(nope) 1")


# ---------------------------------------------------------------------------
# robustness: random soups of special forms never crash the expander

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from proto_ref.language.errors import ProtoError  # noqa: E402

_WORDS = ["if", "let", "let*", "letfed", "rep", "case", "select", "cond", "and", "or",
          "fun", "def", "defstruct", "apply", "delay", "once", "fold-hood", "nbr", "tup",
          "quote", "'a", "1", "#t", "x", "y", "+", "mux", "min-hood", "elt", "else", "()",
          "restrict", "id", "inf", "e", "fold-time", "int-time", "1st", "where", "map"]


def _soup(depth):
    words = st.sampled_from(_WORDS)
    if depth == 0:
        return words
    return st.one_of(words, st.lists(_soup(depth - 1), max_size=5)
                     .map(lambda xs: "(" + " ".join(xs) + ")"))


@settings(max_examples=300)
@given(st.lists(_soup(4), min_size=1, max_size=3))
def test_expander_raises_only_proto_errors_on_form_soup(forms):
    try:
        parse(" ".join(forms))
    except ProtoError as e:
        assert e.span.line >= 1 or e.span.file == "<expr>"
