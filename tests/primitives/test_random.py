"""Random primitives draw from the caller's generator."""

import numpy as np

from proto_ref.language.primitives import lookup


def test_rnd_is_uniform_in_range_and_reproducible():
    lo, hi = np.full(20000, 2.0), np.full(20000, 5.0)
    a = lookup("rnd").impl(np.random.default_rng(7), lo, hi)
    b = lookup("rnd").impl(np.random.default_rng(7), lo, hi)
    assert a.shape == (20000,) and np.array_equal(a, b)
    assert a.min() >= 2.0 and a.max() < 5.0
    assert abs(a.mean() - 3.5) < 0.05


def test_rnd_bounds_are_per_row():
    out = lookup("rnd").impl(np.random.default_rng(0), np.array([0.0, 10.0]),
                             np.array([1.0, 10.0]))
    assert 0 <= out[0] < 1 and out[1] == 10.0


def test_rndint_gives_every_integer_below_n():
    out = lookup("rndint").impl(np.random.default_rng(1), np.full(5000, 4.0))
    assert set(np.unique(out).tolist()) == {0.0, 1.0, 2.0, 3.0}


def test_different_seeds_differ():
    n = np.full(100, 1e6)
    a = lookup("rndint").impl(np.random.default_rng(1), n)
    b = lookup("rndint").impl(np.random.default_rng(2), n)
    assert not np.array_equal(a, b)
