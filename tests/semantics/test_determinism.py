"""Same seed, bit-identical trace; another seed, another trace."""

import numpy as np

from .helpers import trace

SRC = "(rep x 0 (+ x (rnd 0 1) (min-hood (nbr (rnd 0 1)))))"


def _run(seed):
    tr = trace(SRC, rounds=5, rng=np.random.default_rng(seed))
    return np.stack([r.value for r in tr.rounds])


def test_same_seed_same_trace():
    assert np.array_equal(_run(3), _run(3))


def test_other_seed_other_trace():
    assert not np.array_equal(_run(3), _run(4))
