"""The presence rule on the discrete kernel: a measure's field holds exactly
the neighbours whose export for its place arrived, as an nbr's does, also
under message loss, random clock phases and noisy ranging (docs/semantics.md
§3.2). Measured against nbr at the same domain: (sum-hood (nbr 1)) and
(sum-hood (+ 1 (* 0 (nbr-range)))) count the same neighbours at every device
and round, inside a branch too.
"""

import numpy as np
import pytest

from proto_ref.api import evaluate

PROGRAM = ("(tup (sum-hood (nbr 1)) (sum-hood (+ 1 (* 0 (nbr-range))))"
           " (if (< (1st (coord)) 1.5)"
           "     (- (sum-hood (nbr 1)) (sum-hood (+ 1 (* 0 (nbr-range)))))"
           "     0))")


@pytest.mark.parametrize("platform", ["sim", "mica2", "swarmbot"])
def test_measure_presence_equals_nbr_presence(platform):
    pos = np.random.default_rng(2).uniform(0, 3, size=(25, 2))
    for rounds in (1, 2, 6):
        v = np.array(evaluate(PROGRAM, positions=pos, radius=1.0, rounds=rounds,
                              engine="vm", platform=platform))
        assert np.array_equal(v[:, 0], v[:, 1])
        assert not v[:, 2].any()


def test_first_round_on_the_ideal_platform_sees_itself_alone():
    pos = np.random.default_rng(2).uniform(0, 3, size=(25, 2))
    v = evaluate("(sum-hood (+ 1 (* 0 (nbr-range))))", positions=pos, radius=1.0,
                 rounds=1, engine="vm", platform="ideal")
    assert v == [1.0] * 25
