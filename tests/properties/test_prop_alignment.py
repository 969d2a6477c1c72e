"""Alignment: restriction partitions the neighbourhood.

Claim: an ``nbr`` inside one branch of an ``if`` never sees a device that
took the other branch — on the reference and on the compiled path. We count
the neighbours each device hears in each branch and compare with a
brute-force count of the devices in range on the same side of the test.
"""

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from .harness import assert_same_traces, run_reference
from .strategies import budget, small_scenarios

PROGRAM = "(if (< (1st (coord)) {cut}) (sum-hood (nbr 1)) (neg (sum-hood (nbr 1))))"


@budget(100)
@given(small_scenarios(max_devices=50), st.floats(0.1, 0.9))
def test_nbr_in_a_branch_sees_only_that_branch(sc, frac):
    """Claim: (sum-hood (nbr 1)) in a branch counts only same-branch neighbours."""
    pts = sc.positions()
    cut = float(np.quantile(pts[:, 0], frac)) if len(pts) else 0.0
    text = PROGRAM.format(cut=repr(cut))
    rounds = max(sc.rounds, 2)   # neighbours are heard from the previous round on
    value = np.asarray(run_reference(text, pts, sc.radius, rounds).final.value)
    side = pts[:, 0] < cut
    d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
    expected = ((d <= sc.radius) & (side[:, None] == side[None, :])).sum(axis=1)
    expected = np.where(side, expected, -expected)
    assert np.array_equal(value, expected.astype(float)), (text, value, expected)
    assert_same_traces(text, pts, sc.radius, rounds, seed=sc.seed)
