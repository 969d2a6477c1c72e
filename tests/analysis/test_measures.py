"""The paper's measures on arrays whose answers are known."""

import math

import numpy as np
import pytest

from proto_ref.analysis import measures as M
from proto_ref.compare.regions import Region

RNG = np.random.default_rng(5)


def test_polarisation_is_one_when_aligned_and_small_when_random():
    assert M.polarisation(np.tile([[2.0, 0.0]], (50, 1))) == pytest.approx(1.0)
    angles = RNG.uniform(0, 2 * np.pi, 4000)
    rand = np.column_stack([np.cos(angles), np.sin(angles)])
    assert M.polarisation(rand) < 4 / math.sqrt(4000)
    # a runtime tuple of columns, resting robots ignored
    assert M.polarisation((np.array([1.0, 0.0, 3.0]), np.array([0.0, 0.0, 0.0]))) == 1.0


def test_cohesion_counts_the_largest_connected_group():
    a = RNG.uniform(0, 1, (30, 2))
    b = RNG.uniform(0, 1, (10, 2)) + [50.0, 0.0]
    assert M.cohesion(np.vstack([a, b]), radius=2.0) == pytest.approx(30 / 40)
    assert M.cohesion(a, radius=2.0) == 1.0


def test_spacing_of_a_grid_and_recovery_after_a_dip():
    g = np.stack(np.meshgrid(np.arange(5.0), np.arange(5.0)), -1).reshape(-1, 2) * 2.0
    assert M.nearest_spacing(g) == pytest.approx(2.0)
    s = [1.0] * 10 + [0.5, 0.7, 0.9, 0.97, 1.0, 1.01, 1.0]
    assert M.recovery_rounds(s, 10) == 3           # 0.97 is within 5 % of 1.0
    assert M.recovery_rounds([1.0] * 5 + [0.5] * 5, 5) is None
    assert M.recovery_rounds([1.0] * 5 + [1.02] * 5, 5) == 0


def test_magnitudes_and_angle_errors():
    v = np.array([[3.0, 4.0], [0.0, 1.0], [0.0, 0.0]])
    s = M.magnitude_summary(v)
    assert s["median"] == pytest.approx(1.0) and s["n"] == 3
    ang = M.angle_errors(v, np.array([[3.0, 4.0], [1.0, 0.0], [1.0, 0.0]]))
    assert ang.tolist() == pytest.approx([0.0, 90.0])     # the zero row is left out


def test_path_efficiency_of_straight_and_doubled_back_paths():
    dest = Region(shape="disk", center=(10.0, 0.0), radius=1.0)
    detour_x = np.r_[0.0, 1.0, 2.0, 1.0, np.arange(0.0, 12.0)]     # 4 m back and forth
    straight_x = np.r_[np.arange(0.0, 12.0), np.full(4, 11.0)]
    tr = np.stack([np.column_stack([x, 0 * x]) for x in (straight_x, detour_x)], axis=1)
    arrive = M.first_arrival(tr, dest.contains)
    assert arrive.tolist() == [9, 13]
    eff = M.path_efficiency(tr, dest)
    assert eff[0] == pytest.approx(1.0)
    assert eff[1] == pytest.approx(13.0 / 9.0)
    assert M.path_lengths(tr).tolist() == pytest.approx([11.0, 15.0])


def test_rescuers_that_visit_then_return():
    victims = Region(shape="disk", center=(10.0, 0.0), radius=1.0).contains
    base = Region(shape="disk", center=(0.0, 0.0), radius=1.0).contains
    go_back = np.r_[np.arange(0.0, 11.0), np.arange(9.0, -1.0, -1.0)]
    stay = np.r_[np.arange(0.0, 11.0), np.full(10, 10.0)]
    never = np.full(21, 5.0)
    tr = np.stack([np.column_stack([x, 0 * x]) for x in (go_back, stay, never)], axis=1)
    assert M.visited(tr, victims).tolist() == [True, True, False]
    assert M.returned(tr, victims, base).tolist() == [True, False, False]
    reached, back = M.return_rounds(tr, victims, base)
    assert reached.tolist() == [9, 9, -1] and back.tolist() == [19, -1, -1]


def test_success_rate_has_a_wilson_interval():
    s = M.success_rate([True] * 20)
    assert s["rate"] == 1.0 and s["hi"] == 1.0 and 0.8 < s["lo"] < 0.85
    half = M.success_rate([True, False] * 10)
    assert half["lo"] < 0.5 < half["hi"]


def test_spread_and_its_cell():
    s = M.spread([1.0, 2.0, 3.0, None, float("nan")])
    assert (s["mean"], s["sd"], s["min"], s["max"], s["n"]) == (2.0, 1.0, 1.0, 3.0, 3)
    assert M.format_spread(s) == "2 ± 1 (1–3, n=3)"


def test_greedy_progress_matches_kleinrock_silvester_at_15_neighbours():
    # a Poisson field with 15 expected neighbours: the expected best
    # progress toward a far target is about 0.78 of the range
    side, r = 100.0, 3.0
    n = int(15 * side * side / (math.pi * r * r))
    p = RNG.uniform(0, side, (n, 2))
    prog = M.greedy_progress(p, r, [1e4, 50.0], far=0.0)
    inner = (p[:, 0] > r) & (p[:, 0] < side - r) & (p[:, 1] > r) & (p[:, 1] < side - r)
    assert np.mean(prog[inner]) == pytest.approx(0.78, abs=0.03)


def test_hop_counts_along_a_line():
    p = np.column_stack([np.arange(6.0), np.zeros(6)])
    hops = M.hop_counts(p, 1.1, p[:, 0] == 0)
    assert hops.tolist() == [0, 1, 2, 3, 4, 5]
    cut = M.hop_counts(np.vstack([p, [[20.0, 0.0]]]), 1.1, np.r_[p[:, 0] == 0, False])
    assert math.isinf(cut[-1])
