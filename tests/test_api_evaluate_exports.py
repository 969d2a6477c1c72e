"""evaluate on a scenario runs the scenario's resolved platform: its
`exports` key (round timing, kernel/timing.py) must reach the kernel."""
import math

import numpy as np

import proto_ref

GRADIENT = "(rep d (inf) (mux (= (mid) 0) 0 (min-hood+ (+ (nbr d) (nbr-range)))))"


def _front(exports):
    line = np.array([[float(i), 0.0] for i in range(6)])
    values = proto_ref.evaluate(GRADIENT, positions=line, radius=1.5, rounds=4, engine="vm",
                                platform="ideal", scenario={"exports": exports})
    return sum(1 for v in values if not math.isinf(v))


def test_scenario_exports_reach_the_kernel():
    # four rounds on a line: broadcast moves a hop every two rounds, triple every round
    assert _front("broadcast") == 2
    assert _front("triple") == 4
