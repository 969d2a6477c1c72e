"""One test per core form on a three-point line (hand-computed values).

LINE3: points 0, 1, 2 at x = 0, 1, 2 with range 1.5, so N(0) = {0, 1},
N(1) = {0, 1, 2}, N(2) = {1, 2}.
"""

import numpy as np
import pytest

from proto_ref.space.sensors import Environment

from .helpers import final, values


def test_literal_and_pointwise():
    assert final("(+ 1 (* 2 (mid)))") == [1.0, 3.0, 5.0]


def test_tuple_value():
    assert final("(tup (mid) 7)") == [[0.0, 1.0, 2.0], [7.0, 7.0, 7.0]]


def test_let_lambda_and_call():
    assert final("(let ((f (fun (x) (* x x)))) (f (+ (mid) 1)))") == [1.0, 4.0, 9.0]


def test_def_call():
    assert final("(def sq (x) (* x x)) (sq (- (mid) 3))") == [9.0, 4.0, 1.0]


def test_if_selects_per_point():
    assert final("(if (< (mid) 1) 10 20)") == [10.0, 20.0, 20.0]


def test_rep_counts_rounds():
    assert values("(rep c 0 (+ c 1))", rounds=3) == [[1.0] * 3, [2.0] * 3, [3.0] * 3]


def test_rep_first_value_is_init():
    assert values("(rep x 5 x)", rounds=2) == [[5.0] * 3, [5.0] * 3]


def test_letfed_with_two_variables():
    got = final("(letfed ((a 0 (+ a 1)) (b 1 (* b 2))) (tup a b))", rounds=4)
    assert got == [[4.0] * 3, [16.0] * 3]


def test_dt_is_zero_first_then_period():
    assert values("(dt)", rounds=3, period=0.5) == [[0.0] * 3, [0.5] * 3, [0.5] * 3]


def test_time_integral_with_dt():
    got = values("(rep t 0 (+ t (dt)))", rounds=4, period=0.5)
    assert [g[0] for g in got] == [0.0, 0.5, 1.0, 1.5]


def _blinking():
    """sense 1 on at t = 0, 1, 2, off at t = 3, on again from t = 4."""
    return Environment().set("sense", lambda p, t: np.full(len(p), float(t != 3)), index=1)


def test_feedback_resets_in_branch_not_taken():
    got = values("(if (sense 1) (rep c 0 (+ c 1)) -1)", rounds=7, environment=_blinking())
    assert [g[0] for g in got] == [1.0, 2.0, 3.0, -1.0, 1.0, 2.0, 3.0]


def test_mux_evaluates_both_branches_so_state_survives():
    got = values("(mux (sense 1) (rep c 0 (+ c 1)) -1)", rounds=7, environment=_blinking())
    assert [g[0] for g in got] == [1.0, 2.0, 3.0, -1.0, 5.0, 6.0, 7.0]


def test_each_call_site_has_its_own_state():
    src = "(def c () (rep t 0 (+ t 1))) (+ (c) (* 10 (c)))"
    assert final(src, rounds=3) == [33.0] * 3


def test_same_def_in_two_branches_has_separate_state():
    # The counter in the branch not taken resets even though it is the same Def.
    src = "(def c () (rep t 0 (+ t 1))) (if (sense 1) (c) (* 100 (c)))"
    got = values(src, rounds=5, environment=_blinking())
    assert [g[0] for g in got] == [1.0, 2.0, 3.0, 100.0, 1.0]


def test_lambda_called_twice_has_two_states():
    src = "(let ((f (fun () (rep t 0 (+ t 1))))) (tup (f) (f)))"
    assert final(src, rounds=2) == [[2.0] * 3, [2.0] * 3]


def test_delay_gives_previous_value():
    got = values("(delay (rep c 0 (+ c 1)))", rounds=3)
    assert [g[0] for g in got][1:] == [1.0, 2.0]


def test_restrict_garbage_outside_domain_does_not_raise():
    # log of a negative number and division by zero happen only outside the domain.
    assert final("(if (> (mid) 0) (/ 1 (mid)) 0)") == [0.0, 1.0, 0.5]


def test_value_dependent_fault_outside_domain_is_not_an_error():
    assert final("(if (< (mid) 1) (elt (tup 4 5) (mid)) 9)") == [4.0, 9.0, 9.0]


@pytest.mark.parametrize("src, expect", [
    ("(min-hood (nbr (tup (- 5 (mid)) (mid))))", [[4.0, 3.0, 3.0], [1.0, 2.0, 2.0]]),
    ("(max-hood (nbr (tup 1 (mid))))", [[1.0] * 3, [1.0, 2.0, 2.0]]),
])
def test_summaries_compare_tuples_lexicographically(src, expect):
    assert final(src, rounds=2) == expect
