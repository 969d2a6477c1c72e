"""Run-time faults of a program are located ProtoErrors, never tracebacks."""

import pytest

from proto_ref.language.core import Call, Let, Lit, Program, Var
from proto_ref.language.errors import ProtoArityError, ProtoError, ProtoTypeError
from proto_ref.semantics.reference import run

from .helpers import LINE3, TinyMedium, trace


@pytest.mark.parametrize("src, line, column", [
    ("(+ 1\n   (* 2 (tup 1 2) (tup 3)))", 2, 4),     # two tuples to *
    ("(let ((v (tup 1 2)))\n  (+ v 3))", 2, 3),       # vector + scalar
    ("(elt (tup 1 2) 5)", 1, 1),                      # elt out of range
])
def test_type_errors_carry_the_span_of_the_form(src, line, column):
    with pytest.raises(ProtoTypeError) as err:
        trace(src)
    assert (err.value.span.line, err.value.span.column) == (line, column)


def test_program_value_must_be_local():
    with pytest.raises(ProtoTypeError, match="field"):
        trace("(nbr 1)")


def test_calling_a_number_is_a_type_error():
    main = Let((("x", Lit(1.0)),), Call(Var("x"), (Lit(2.0),)))
    with pytest.raises(ProtoTypeError, match="cannot call"):
        run(Program(defs=(), main=main), TinyMedium(LINE3, 1.5), rounds=1)


def test_wrong_arity_of_a_lambda_value():
    from proto_ref.language.core import Lambda
    main = Let((("f", Lambda(("a",), Var("a"))),), Call(Var("f"), (Lit(1.0), Lit(2.0))))
    with pytest.raises(ProtoArityError):
        run(Program(defs=(), main=main), TinyMedium(LINE3, 1.5), rounds=1)


def test_every_error_is_a_proto_error():
    assert issubclass(ProtoTypeError, ProtoError)
