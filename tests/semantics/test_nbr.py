"""nbr, measures, alignment and every hood summary on LINE3 (hand-computed).

After one round, ``(nbr (mid))`` at 0 is {0: 0, 1: 1}, at 1 {0: 0, 1: 1,
2: 2}, at 2 {1: 1, 2: 2}. Weights are 1, 2, 3 where given.
"""

import numpy as np
import pytest

from proto_ref.language.core import Call, Lambda, Lit, Nbr, Prim, Program, Var
from proto_ref.language.errors import ProtoFormError, ProtoTypeError
from proto_ref.semantics.reference import run
from proto_ref.space.sensors import Environment

from .helpers import LINE3, TinyMedium, final, values

W = [1.0, 2.0, 3.0]


def test_round_zero_sees_only_itself():
    assert values("(min-hood (nbr (mid)))", rounds=2) == [[0.0, 1.0, 2.0], [0.0, 0.0, 1.0]]


def test_neighbour_values_are_one_round_old():
    # Own value k+1 on the self edge, the neighbours' exports of round k-1 (= k).
    got = values("(min-hood (nbr (rep t 0 (+ t 1))))", rounds=4)
    assert [g[1] for g in got] == [1.0, 1.0, 2.0, 3.0]
    got = values("(max-hood (nbr (rep t 0 (+ t 1))))", rounds=3)
    assert [g[1] for g in got] == [1.0, 2.0, 3.0]


@pytest.mark.parametrize("src, expect", [
    ("(min-hood (nbr (mid)))", [0.0, 0.0, 1.0]),
    ("(max-hood (nbr (mid)))", [1.0, 2.0, 2.0]),
    ("(min-hood+ (nbr (mid)))", [1.0, 0.0, 1.0]),
    ("(max-hood+ (nbr (mid)))", [1.0, 2.0, 1.0]),
    ("(sum-hood (nbr (mid)))", [1.0, 3.0, 3.0]),
    ("(int-hood (nbr (mid)))", [2.0, 8.0, 8.0]),
    ("(int-hood 1)", [3.0, 6.0, 5.0]),
    ("(any-hood (nbr (= (mid) 2)))", [0.0, 1.0, 1.0]),
    ("(any-hood+ (nbr (= (mid) 2)))", [0.0, 1.0, 0.0]),
    ("(all-hood (nbr (< (mid) 2)))", [1.0, 0.0, 0.0]),
    ("(all-hood+ (nbr (< (mid) 2)))", [1.0, 0.0, 1.0]),
])
def test_every_summary(src, expect):
    assert final(src, rounds=2, weights=W) == expect


def test_min_hood_plus_of_a_lonely_point_is_inf():
    assert final("(min-hood+ (nbr 1))", positions=[[0.0, 0.0]], rounds=2) == [np.inf]


@pytest.mark.parametrize("src, expect", [
    ("(max-hood (nbr-range))", [1.0, 1.0, 1.0]),
    ("(min-hood (nbr-lag))", [0.0, 0.0, 0.0]),
    ("(max-hood (nbr-lag))", [1.0, 1.0, 1.0]),
    ("(sum-hood (nbr-vec))", [[1.0, 0.0, -1.0], [0.0, 0.0, 0.0]]),
    ("(sum-hood (infinitesimal))", [3.0, 6.0, 5.0]),
    ("(sum-hood (is-self))", [1.0, 1.0, 1.0]),
])
def test_measures(src, expect):
    # Round 1: every neighbour's export of the measure's place has arrived.
    assert final(src, weights=W, rounds=2) == expect


def test_measures_in_round_zero_see_only_the_point_itself():
    # Presence rule: no neighbour has exported anything yet.
    assert values("(max-hood (nbr-range))", rounds=2) == [[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]]
    assert values("(min-hood+ (nbr-range))", rounds=1) == [[np.inf] * 3]
    assert values("(sum-hood (infinitesimal))", rounds=1, weights=W) == [[1.0, 2.0, 3.0]]


def test_measure_inside_a_branch_sees_only_that_branch():
    # Points 0, 1 take the first branch, 2 the second: at 1 the measure of the
    # first branch hears 0 (range 1) but not 2; at 2 the other branch's
    # measure hears no one.
    src = "(if (< (mid) 2) (sum-hood (nbr-range)) (+ 10 (sum-hood (nbr-range))))"
    assert values(src, rounds=2) == [[0.0, 0.0, 10.0], [1.0, 1.0, 10.0]]


def test_two_measures_are_two_places():
    # The measure in the branch is a place of its own: a point that was not in
    # that branch last round is absent there, while a measure outside it hears it.
    env = Environment().set("sense", lambda p, t: float(t >= 1) * (p[:, 0] >= 0), index=1)
    src = "(+ (sum-hood (nbr-range)) (if (sense 1) (* 10 (sum-hood (nbr-range))) 0))"
    assert values(src, rounds=3, environment=env) == [[0.0, 0.0, 0.0], [1.0, 2.0, 1.0],
                                                        [11.0, 22.0, 11.0]]


def test_pointwise_lifts_over_fields_with_local_broadcast():
    # At edge (x, y): nbr-range + x's own mid.
    assert final("(max-hood (+ (nbr-range) (mid)))", rounds=2) == [1.0, 2.0, 3.0]


def test_fold_hood_with_a_lambda():
    assert final("(fold-hood (fun (acc v) (+ acc (* v v))) 0 (mid))", rounds=2) == \
        [1.0, 5.0, 5.0]


def test_fold_hood_lambda_sees_captured_local():
    src = "(let ((k (+ (mid) 1))) (fold-hood (fun (acc v) (+ acc (* k v))) 0 (mid)))"
    assert final(src, rounds=2) == [1.0, 6.0, 9.0]


def test_nbr_inside_if_never_sees_the_other_branch():
    # Point 1 is in the second branch; 0 (first branch) must be absent from its field.
    src = "(if (= (mid) 0) (min-hood (nbr 100)) (min-hood (nbr (mid))))"
    assert final(src, rounds=3) == [100.0, 1.0, 1.0]


def test_mux_nbr_sees_every_neighbour():
    src = "(mux (= (mid) 0) (min-hood (nbr 100)) (min-hood (nbr (mid))))"
    assert final(src, rounds=3) == [100.0, 0.0, 1.0]


def test_restricted_nbr_counts_only_domain_neighbours():
    assert values("(if (< (mid) 2) (sum-hood (nbr 1)) -1)", rounds=2) == \
        [[1.0, 1.0, -1.0], [2.0, 2.0, -1.0]]


def test_neighbour_outside_domain_last_round_is_absent():
    # Point 0 enters the domain at t = 1: in that round point 1 cannot hear it yet.
    env = Environment().set("sense", lambda p, t: np.where(p[:, 0] > 0.5, 1.0, float(t >= 1)),
                            index=1)
    got = values("(if (sense 1) (sum-hood (nbr 1)) -1)", rounds=3, environment=env)
    assert got == [[-1.0, 1.0, 1.0], [2.0, 2.0, 2.0], [2.0, 3.0, 2.0]]


def test_nbr_of_a_field_through_a_lambda_is_a_located_type_error():
    # Built as core so the front end's static check cannot catch it first.
    f = Lambda(("x",), Nbr(Var("x")))
    main = Prim("min-hood", (Nbr(Call(f, (Prim("nbr-range", ()),))),))
    medium = TinyMedium(LINE3, 1.5)
    with pytest.raises(ProtoTypeError, match="argument of nbr is a neighbourhood field, x"):
        run(Program(defs=(), main=main), medium, rounds=1)


def test_nbr_over_an_expression_that_uses_nbr():
    # Each inner nbr is its own export: (min-hood (nbr (mid))) is 0, 0, 1 from
    # round 1 on; the outer nbr shares those values one round later.
    src = "(min-hood (nbr (min-hood (nbr (mid)))))"
    assert values(src, rounds=3) == [[0.0, 1.0, 2.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]]


