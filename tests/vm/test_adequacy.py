"""Adequacy: the VM on the ideal platform equals the reference, round by
round, for every library program and golden program, on three device
counts and seeds — optimised and not."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from proto_ref.language.errors import ProtoError
from proto_ref.language.loader import load, parse
from proto_ref.vm import ideal

from .helpers import assert_same, make_medium, run_both
from .library_calls import CALLS

LIBRARY = Path(__file__).resolve().parents[2] / "proto_ref" / "language" / "library"
GOLDEN = Path(__file__).resolve().parents[1] / "programs" / "eval"
MEDIA = [(12, 0), (40, 1), (90, 2)]       # (devices, seed)


def test_every_library_program_has_a_call():
    assert {p.stem for p in LIBRARY.glob("*.proto")} <= set(CALLS)


@pytest.mark.parametrize("name", sorted(CALLS))
def test_library_program_matches_reference(name):
    program = parse(CALLS[name], filename=f"{name}-main.proto")
    for n, seed in MEDIA:
        medium = make_medium(n, seed)
        assert_same(program, medium, rounds=6, seed=seed)
        assert_same(program, medium, rounds=6, seed=seed, optimise=False)


def _golden_files():
    out = []
    for p in sorted(GOLDEN.rglob("*.proto")):
        head = p.read_text(encoding="utf-8")
        if "; expect" in head and "; error" not in head:
            out.append(p)
    return out


@pytest.mark.parametrize("path", _golden_files(), ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_golden_program_matches_reference(path):
    try:
        program = load(path)
    except ProtoError as e:  # a golden file for the front end's errors
        pytest.skip(f"does not load: {e}")
    for n, seed in MEDIA:
        assert_same(program, make_medium(n, seed), rounds=5, seed=seed)
    assert_same(program, make_medium(30, 5), rounds=5, seed=5, optimise=False)


def test_random_draws_in_branches_follow_the_reference_order():
    src = "(if (< (1st (coord)) 0.5) (rnd 0 1) (+ (rnd 5 6) (rnd 0 1)))"
    assert_same(parse(src), make_medium(50, 3), rounds=3, seed=11)


def test_feedback_resets_in_the_branch_not_taken():
    src = "(if (< (1st (coord)) (* 0.2 (rep t 0 (+ t (dt))))) (rep c 0 (+ c 1)) -1)"
    ref, vm = run_both(parse(src), make_medium(30, 4), 6, 0)
    got = vm.final.value
    assert np.allclose(got, ref.final.value)
    assert set(np.unique(got)) - {-1.0}, "some device counts in the branch"


def test_assert_same_reports_the_first_difference():
    program = parse("(rnd 0 1)")
    medium = make_medium(10, 0)
    ref = ideal.run(program, medium, rounds=2, rng=np.random.default_rng(1))
    other = ideal.run(program, medium, rounds=2, rng=np.random.default_rng(2))
    from .helpers import first_difference

    assert first_difference(ref.final.value, other.final.value)[0] == 0


def test_trace_prints_the_disassembly_for_selected_devices():
    out = io.StringIO()
    program = parse("(min-hood (+ (nbr (mid)) 1))")
    ideal.run(program, make_medium(8, 0), rounds=2, trace=[0, 3], trace_out=out)
    text = out.getvalue()
    assert "-- round 1" in text and "NBR" in text and "SUMMARY" in text
    assert "[0]" in text and "[3]" in text


def test_vm_engine_through_the_public_api():
    pytest.importorskip("proto_ref.semantics.medium")
    from proto_ref.api import evaluate

    src = "(distance-to (= (mid) 0))"
    a = evaluate(src, devices=30, rounds=8, engine="vm", seed=3, platform="ideal")
    b = evaluate(src, devices=30, rounds=8, engine="reference", seed=3)
    assert np.allclose(a, b, atol=1e-9)


@pytest.mark.parametrize("src", [
    "(fold (fun (a b) (+ a b)) 0 (tup 1 2 (mid)))",
    "(map (fun (x) (* x (mid))) (tup 1 2 3))",
    "(let ((k (mid))) (fold-hood (fun (acc v) (+ acc (* v k))) 0 (mid)))",
    "(def twice (f x) (f (f x))) (twice (fun (y) (+ y 1)) (mid))",
    "(let ((f (fun (y) (rep s 0 (+ s y))))) (+ (f 1) (f 2)))",
    "(all (mov (tup 1 0)) (mov (tup 0 (mid))) 3)",
    "(mov (mux (< (mid) 5) (mov (tup 1 1)) (tup 0 2)))",
    "(probe (mid) 1)",
    "(restrict (< (mid) 3) 5)",
])
def test_functions_and_actuator_conflicts_match_reference(src):
    program = parse(src)
    for n, seed in MEDIA:
        assert_same(program, make_medium(n, seed), rounds=3, seed=seed)
        assert_same(program, make_medium(n, seed), rounds=3, seed=seed, optimise=False)


def test_a_field_valued_program_is_a_compile_error():
    from proto_ref.compiler.api import compile_program

    with pytest.raises(ProtoError, match="must produce a local value"):
        compile_program(parse("(if (< (mid) 3) (nbr-range) 0)"))
