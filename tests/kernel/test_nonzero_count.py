"""``runtime.nonzero_count`` (numpy's count without its wrapper, on the
kernel's and the fused round's hot paths) is ``np.count_nonzero``."""

import numpy as np

from proto_ref.runtime import nonzero_count


def test_nonzero_count_is_numpys():
    rng = np.random.default_rng(0)
    cases = [rng.random(1000) < 0.5, np.ones(7, dtype=bool), np.zeros(0, dtype=bool),
             rng.normal(size=(40, 3)), np.array([0.0, -0.0, np.nan, 1.0]),
             (rng.random(50) < 0.3)[::3], rng.integers(-2, 3, 64), np.array(True)]
    for a in cases:
        got = nonzero_count(a)
        assert got == np.count_nonzero(a) and int(got) == got
