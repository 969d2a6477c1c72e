"""Every scalar pointwise entry: rows are independent, results float64."""

import itertools

import numpy as np
import pytest

from proto_ref.language import primitives as P

SAMPLES = [-7.0, -0.5, 0.0, 0.5, 1.0, 3.0, np.inf, -np.inf, np.nan]
SCALARISH = {"scalar", "bool", "number", "any", "T"}


def _scalar_entries():
    for p in P.TABLE.values():
        if p.kind != "pointwise" or p.min_args == 0:
            continue
        sig = P.parse_signature(p.signature)
        types = [sig.param(i) for i in range(p.min_args)]
        if all(t in SCALARISH for t in types) and sig.result in SCALARISH:
            yield p


@pytest.mark.parametrize("p", list(_scalar_entries()), ids=lambda p: p.name)
def test_rows_are_independent_and_float(p):
    combos = list(itertools.product(SAMPLES, repeat=p.min_args))
    cols = [np.array(c, dtype=float) for c in zip(*combos)]
    with np.errstate(all="raise"):
        batch = p.impl(*cols)
    assert isinstance(batch, np.ndarray) and batch.dtype == np.float64
    assert batch.shape == (len(combos),)
    for r, combo in enumerate(combos):
        one = p.impl(*(np.array([x]) for x in combo))
        np.testing.assert_array_equal(one, batch[r:r + 1], err_msg=f"{p.name}{combo}")
