"""Multi-device behaviour MIT Proto shows, hand-computed on small layouts,
on both engines (reference and vm on the ideal platform): aligned measures
in branches and first rounds, an `if` whose branches are both `nbr`
fields, a field-valued `if` test, `nbr` over an expression that uses `nbr`,
and MIT Proto's fold signatures (issue 17; docs/semantics.md §3.2, §9).

Layout T (range 4.5): 0 (0,0), 1 (3,0), 2 (6,0), 3 (9,0), 4 (3,3).
Neighbours: 0 {1, 4}, 1 {0, 2, 4}, 2 {1, 3, 4}, 3 {2}, 4 {0, 1, 2}.
Ranges: 0-1, 1-2, 2-3, 1-4 are 3; 0-4 and 2-4 are 4.2426.
"""

import re

import numpy as np
import pytest

from proto_ref.api import evaluate
from proto_ref.compare.cone import abstraction_violations
from proto_ref.language.errors import ProtoTypeError
from proto_ref.language.loader import parse

T = [[0, 0], [3, 0], [6, 0], [9, 0], [3, 3]]
R = 4.5
D = float(np.hypot(3, 3))
ENGINES = [("reference", {}), ("vm", {"platform": "ideal"})]


def run(src, rounds):
    out = [evaluate(src, positions=T, radius=R, rounds=rounds, engine=e, **kw)
           for e, kw in ENGINES]
    assert out[0] == out[1], f"engines differ: {out}"
    return out[0]


def test_first_round_a_device_sees_itself_alone():
    assert run("(max-hood (nbr-range))", 1) == [0.0] * 5
    assert run("(min-hood+ (nbr-range))", 1) == [np.inf] * 5
    assert run("(max-hood (nbr-range))", 2) == [D, 3.0, D, 3.0, D]


def test_measure_in_a_branch_counts_only_that_branch():
    # x < 5 takes the first branch: 0, 1, 4. At 1 the neighbours within 3.5
    # are 0, 2, 4; 2 took the other branch, so the count is 1 (itself) + 2.
    # At 2 (other branch): neighbours within 3.5 in its branch: 3 only.
    src = "(if (< (1st (coord)) 5) (sum-hood (< (nbr-range) 3.5)) (- 0 (sum-hood (< (nbr-range) 3.5))))"
    assert run(src, 1) == [1.0, 1.0, -1.0, -1.0, 1.0]
    assert run(src, 2) == [2.0, 3.0, -2.0, -2.0, 2.0]


def test_if_whose_branches_are_both_nbr_fields():
    # The test holds everywhere: this is (min-hood (nbr (mid))).
    src = "(min-hood (if (< (2nd (coord)) 1000) (nbr (mid)) (nbr (+ 100 (mid)))))"
    assert run(src, 2) == [0.0, 0.0, 1.0, 2.0, 0.0]
    # x < 5 splits the swarm: 2 and 3 take the second branch and see each other only.
    src = "(min-hood (if (< (1st (coord)) 5) (nbr (mid)) (nbr (+ 100 (mid)))))"
    assert run(src, 2) == [0.0, 0.0, 102.0, 102.0, 0.0]


def test_field_valued_if_test_selects_per_neighbour():
    # (int-hood (if (< (nbr-range) 4) 1 0)) is the mux form on both engines.
    a = run("(sum-hood (if (< (nbr-range) 4) 1 0))", 2)
    b = run("(sum-hood (mux (< (nbr-range) 4) 1 0))", 2)
    assert a == b == [2.0, 4.0, 3.0, 2.0, 2.0]
    # and / or / where / case / select on neighbourhood fields
    assert run("(sum-hood (and (> (nbr-range) 0) (< (nbr-range) 4)))", 2) == \
        [1.0, 3.0, 2.0, 1.0, 1.0]
    assert run("(sum-hood (case (nbr (mid)) (0 100) (1 10) 1))", 2) == \
        [111.0, 112.0, 13.0, 2.0, 112.0]


def test_nbr_over_an_expression_that_uses_nbr():
    # inner (min-hood (nbr (mid))) in round 1: 0 0 1 2 0; the outer nbr hears
    # round-0 inner values (each device's own mid) in round 1.
    assert run("(min-hood (nbr (min-hood (nbr (mid)))))", 2) == [0.0, 0.0, 1.0, 2.0, 0.0]
    assert run("(min-hood (nbr (min-hood (nbr (mid)))))", 3) == [0.0, 0.0, 0.0, 1.0, 0.0]
    # distance-to's front moves a hop every two rounds (its nbr exports the
    # feedback's previous value): 1 and 4 know their distance in round 2,
    # and in round 3 the outer nbr at 2 hears 1's round-2 tuple (3, 3).
    got = run("(min-hood (nbr (tup (distance-to (= (mid) 0)) 3)))", 4)
    assert got == [[0.0, 3.0], [0.0, 3.0], [3.0, 3.0], [np.inf, 3.0], [0.0, 3.0]]


def test_fold_signatures_are_mit_protos():
    # no base, the device itself included: the sum of the ids it hears
    assert run("(fold-hood-plus + (fun (x) x) (mid))", 2) == [5.0, 7.0, 10.0, 5.0, 7.0]
    assert run("(fold-hood-plus* + (nbr (mid)))", 2) == [5.0, 7.0, 10.0, 5.0, 7.0]
    assert run("(fold-hood-plus max (fun (x) (* 2 x)) (mid))", 2) == [8.0, 8.0, 8.0, 6.0, 8.0]
    assert run("(fold-hood + 0 (mid))", 2) == [5.0, 7.0, 10.0, 5.0, 7.0]
    assert run("(fold-hood* + 1 (nbr (mid)))", 2) == [6.0, 8.0, 11.0, 6.0, 8.0]
    # a device alone gets its own value back without a call of the folder
    assert run("(fold-hood-plus* + (nbr (mid)))", 1) == [0.0, 1.0, 2.0, 3.0, 4.0]


def test_wrong_fold_arity_is_a_located_error_without_internals():
    with pytest.raises(Exception) as info:
        evaluate("(fold-hood-plus + 0 (mid) 1)", positions=T, radius=R)
    assert "float()" not in str(info.value) and "1:1" in str(info.value)


@pytest.mark.parametrize("src, named", [
    ("(nbr (nbr 1))", "(nbr 1)"), ("(min-hood (nbr (nbr-range)))", "(nbr-range)")])
def test_nbr_of_a_field_is_located_and_named(src, named):
    for e, kw in ENGINES:
        with pytest.raises(ProtoTypeError, match=re.escape(f"neighbourhood field, {named}")) as info:
            evaluate(src, positions=T, radius=R, engine=e, **kw)
        assert info.value.span.line == 1


@pytest.mark.parametrize("src, col", [
    ("(if (< (nbr-range) 4) 1 0)", 1),
    ("(mov (if (< (nbr-range) 4) (tup 1 0) (tup 0 1)))", 6),
    ("(let ((f (if (< (nbr-range) 4) 1 0))) (sum-hood f))", 10)])
def test_field_test_outside_any_hood_computation_is_located(src, col):
    for e, kw in ENGINES:
        with pytest.raises(ProtoTypeError, match="outside any hood computation") as info:
            evaluate(src, positions=T, radius=R, rounds=2, engine=e, **kw)
        assert (info.value.span.line, info.value.span.column) == (1, col)


@pytest.mark.parametrize("name", ["distance-to", "dilate", "broadcast"])
def test_headline_programs_are_not_flagged_non_continuous(name):
    calls = {"distance-to": "(distance-to (sense 1))", "dilate": "(dilate (sense 1) 5)",
             "broadcast": "(broadcast (sense 1) (coord))"}
    assert abstraction_violations(parse(calls[name])) == []
