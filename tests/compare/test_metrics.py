"""The approximation-error metrics on small hand-computed cases."""

import math

import numpy as np
import pytest

from proto_ref.compare import metrics as M

INF = math.inf


def test_scalar_errors_by_hand():
    o = np.array([1.0, 2.0, 4.0, INF, 5.0])
    ref = np.array([1.0, 1.0, 2.0, INF, 7.0])
    e = M.scalar_errors(o, ref, ref_range=10.0)
    # finite errors: 0, 1, 2, -2
    assert e["n_finite"] == 4
    assert e["rms"] == pytest.approx(math.sqrt((0 + 1 + 4 + 4) / 4))
    assert e["max_abs_error"] == 2.0
    assert e["mean_error"] == pytest.approx(0.25)
    assert e["mean_relative_error"] == pytest.approx(5 / 4 / 10)
    assert e["p95_relative_error"] == pytest.approx(np.percentile([0, .1, .2, .2], 95))
    assert e["infinite_agreement"] == 1.0


def test_infinite_disagreement_counted_apart_from_finite_error():
    o = np.array([INF, 1.0, 1.0])
    ref = np.array([3.0, 1.0, INF])
    e = M.scalar_errors(o, ref, 1.0)
    assert e["infinite_agreement"] == pytest.approx(1 / 3)
    assert e["n_finite"] == 1 and e["rms"] == 0.0


def test_value_range_ignores_infinities():
    assert M.value_range([INF, 2.0, -1.0, np.nan]) == 3.0


def test_interpolator_exact_on_mesh_points_and_linear_between():
    mesh = np.array([[0.0, 0.0], [1.0, 0.0]])
    it = M.Interpolator(mesh, k=2)
    v = np.array([0.0, 10.0])
    out = it(v, np.array([[0.0, 0.0], [0.5, 0.0], [0.25, 0.0]]))
    # inverse squared distance: at 0.25 weights 16 and 16/9 -> 10 * (16/9) / (16 + 16/9)
    assert out[0] == 0.0 and out[1] == pytest.approx(5.0)
    assert out[2] == pytest.approx(10 * (16 / 9) / (16 + 16 / 9))


def test_interpolator_does_not_average_infinities():
    mesh = np.array([[0.0], [1.0], [2.0]])
    it = M.Interpolator(mesh, k=2)
    v = np.array([INF, 4.0, 6.0])
    out = it(v, np.array([[0.1], [0.9], [1.5]]))
    assert out[0] == INF               # nearest point is infinite: stays infinite
    assert out[1] == 4.0               # only the finite neighbour is weighted
    assert out[2] == pytest.approx(5.0)


def test_interpolator_reads_tuples_componentwise():
    mesh = np.array([[0.0, 0.0], [2.0, 0.0]])
    it = M.Interpolator(mesh, k=2)
    vx, vy = it((np.array([0.0, 2.0]), np.array([1.0, 1.0])), np.array([[1.0, 0.0]]))
    assert vx[0] == pytest.approx(1.0) and vy[0] == pytest.approx(1.0)


def test_bins_give_ratio_to_true_value():
    cov = np.array([0.5, 1.5, 1.6, 2.5])
    ref = np.array([1.0, 2.0, 2.0, 4.0])
    o = np.array([1.0, 2.2, 2.4, 4.0])
    edges = M.bin_edges(cov, bin_width=1.0)
    assert edges.tolist() == [0.0, 1.0, 2.0, 3.0]
    b = M.scalar_bins(cov, o, ref, edges)
    assert [x["count"] for x in b] == [1, 2, 1]
    assert b[1]["mean_ratio"] == pytest.approx((1.1 + 1.2) / 2)
    assert b[1]["mean_error"] == pytest.approx(0.3)


def test_boolean_agreement_and_bands():
    o = np.array([1.0, 1.0, 0.0, 0.0, 2.0])          # Proto: non-zero is true
    ref = np.array([0.9, 0.2, 0.1, 0.8, 1.0])        # interpolated: true above 1/2
    assert M.boolean_agreement(o, ref) == pytest.approx(3 / 5)
    cov = np.array([0.05, 0.15, 0.15, 0.25, 0.25])
    b = M.boolean_bins(cov, o, ref, np.array([0.0, 0.1, 0.2, 0.3]))
    assert [x["agreement"] for x in b] == [1.0, 0.5, 0.5]


def test_vector_angle_and_magnitude_ratio():
    o = (np.array([1.0, 0.0, 0.0]), np.array([0.0, 2.0, 0.0]))
    ref = (np.array([1.0, 1.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    v = M.vector_errors(o, ref)
    # angles: 45 deg and 90 deg (the zero output vector is left out)
    assert v["n_angle"] == 2
    assert v["mean_angle_error"] == pytest.approx((math.pi / 4 + math.pi / 2) / 2)
    assert v["magnitude_ratio"] == pytest.approx((1 + 2 + 0) / (math.sqrt(2) + 1 + 1))


def test_settle_round_counts_rounds_until_it_stays_below():
    errs = [0.5, 0.2, 0.04, 0.06, 0.03, 0.02]
    assert M.settle_round(errs, 0, 6, 0.05) == 4
    assert M.settle_round(errs, 2, 6, 0.05) == 2
    assert M.settle_round([0.5, 0.4], 0, 2, 0.05) is None
    assert M.settle_round([0.01, 0.01], 0, 2, 0.05) == 0
    assert M.epochs(10, [3, 7]) == [(0, 3), (3, 7), (7, 10)]


def test_settle_distance_is_against_the_runs_own_settled_value():
    settled = np.array([0.0, 5.0, 10.0, np.inf])
    assert M.settle_distance(settled, settled, 10.0) == 0.0
    # one device 2 off (0.2 of the scale), one still infinite: (0.2 + 1) / 4
    o = np.array([0.0, 7.0, np.inf, np.inf])
    assert M.settle_distance(o, settled, 10.0) == pytest.approx(1.2 / 4)
    assert M.settle_distance(np.array([1.0, 0.0]), np.array([1.0, 1.0]), 1.0,
                             boolean=True) == 0.5
    # the reference's decision is its interpolated value above 1/2
    assert M.settle_distance(np.array([0.6, 0.4]), np.array([0.9, 0.9]), 1.0,
                             boolean=True, reference=True) == 0.5


def test_an_epoch_converged_only_if_it_then_held_still():
    d = [0.9, 0.5, 0.2, 0.04, 0.03, 0.01, 0.0, 0.0, 0.0, 0.0]
    assert M.settle_epoch(d, 0.05, hold=5) == {"rounds": 3, "converged": True,
                                               "stable_rounds": 7}
    # still moving when the next perturbation came: not a settle time
    late = [0.9, 0.8, 0.6, 0.4, 0.2, 0.1, 0.07, 0.04, 0.01, 0.0]
    assert M.settle_epoch(late, 0.05, hold=5) == {"rounds": None, "converged": False,
                                                  "stable_rounds": 3}
    assert M.hold_rounds(200, 19) == 19 and M.hold_rounds(30, 19) == 15
    assert M.hold_rounds(1, 19) == 1


def test_sliced_wasserstein_of_a_translation_and_seeding():
    rng = np.random.default_rng(1)
    a = rng.random((300, 2))
    b = a + np.array([0.3, 0.0])
    w = M.sliced_wasserstein(a, b, np.random.default_rng(0), 200)
    # the projection of a shift s on a random unit direction u is |s . u|:
    # mean over directions of |cos| is 2/pi in 2D
    assert w == pytest.approx(0.3 * 2 / math.pi, rel=0.1)
    assert M.sliced_wasserstein(a, a, np.random.default_rng(0)) == pytest.approx(0.0, abs=1e-12)
    assert w == M.sliced_wasserstein(a, b, np.random.default_rng(0), 200)


def test_abstraction_cone_follows_definitions_and_actuators():
    from proto_ref.compare.cone import abstraction_violations, returns_boolean
    from proto_ref.language.loader import parse

    prog = parse("(def noisy (x) (+ x (rnd 0 1)))\n"
                 "(tup (green (< (sense 1) 1)) (noisy (mid)))")
    assert abstraction_violations(prog) == ["mid", "rnd"]
    assert abstraction_violations(prog, "green") == []
    dil = parse("(dilate (sense 1) 2)")
    assert returns_boolean(dil, dil.main)
    dist = parse("(distance-to (sense 1))")
    assert not returns_boolean(dist, dist.main)
