"""Cases where the two engines disagreed (issue 16): folding of mux/if over
tuples of unequal lengths and mixed shapes, static type errors that check
missed, and mov on the reference in ``evaluate``."""

import pytest

import proto_ref
from proto_ref.compiler.api import check_program
from proto_ref.language import loader
from proto_ref.language.errors import ProtoTypeError


def both(src, **kw):
    out = []
    for engine in ("reference", "vm"):
        try:
            out.append(proto_ref.evaluate(src, engine=engine, platform="ideal", **kw))
        except ProtoTypeError as e:
            out.append((type(e).__name__, e.span.line, e.span.column))
    return out


@pytest.mark.parametrize("src, expected", [
    ("(if 1 (tup 5) (tup 1 2))", [[5.0, 0.0]]),           # folding keeps the padding
    ("(if 0 (tup 5) (tup 1 2))", [[1.0, 2.0]]),
    ("(mux 1 (tup 5) (tup 1 2))", [[5.0, 0.0]]),
    ("(if 1 5 6)", [5.0]),
])
def test_folded_choice_keeps_padding(src, expected):
    ref, vm = both(src)
    assert ref == vm == expected


@pytest.mark.parametrize("src", [
    "(if 1 (tup) 0.5)", "(mux 0 (coord) 3)", "(mux (sense 1) (coord) 3)",
    "(+ (tup 1 2) 3)", "(- 3 (tup 1))", "(if 0 (elt 3 1) 5)",
    "(mux 1 (tup 1) (tup (tup 1) 2))",
])
def test_type_errors_agree_and_check_finds_them(src):
    ref, vm = both(src)
    assert ref == vm and ref[0] == "ProtoTypeError"
    with pytest.raises(ProtoTypeError):
        check_program(loader.parse(src))


def test_folding_a_constant_mux_keeps_a_faulting_branch():
    # both branches of a mux are evaluated: dropping one would hide its fault
    ref, vm = both("(mux 1 5 (elt (tup 1 2) (sense 1)))")
    assert ref == vm


def test_check_accepts_padded_sums():
    assert check_program(loader.parse("(+ (tup 1 2) (tup 1))")).output_type == "(vector 2)"
    assert check_program(loader.parse("(if 1 (tup 5) (tup 1 2))")).output_type == "(vector 2)"


def test_reference_moves_devices_under_mov():
    src = "(all (mov (tup 1 0)) (coord))"
    ref, vm = both(src, rounds=4)
    assert ref == vm == [[3.0, 0.0]]
    ref, vm = both(src, rounds=4, devices=5, seed=3)
    assert ref == vm


def test_unrestricting_a_body_keeps_its_value_dependent_faults():
    # the elt index differs between devices only outside the branch's domain
    src = "(if (> (mid) 2) (elt (tup 1 2 3 4) (mid)) 0)"
    ref, vm = both(src, devices=4, seed=7, radius=60.0)
    assert ref == vm == [0.0, 0.0, 0.0, 4.0]
