"""The seed paper's programs as printed (typographic repairs only) check,
compile and run, and the compiled path on the ideal platform equals the
reference on them, device by device and round by round, with and without
motion (issue 10's "Done when").

The layout is small and fixed; three Boolean regions drive the parameters
(sources, movers/rescuers, victims). Each run is a few hundred
device-rounds, so the file adds a few seconds.
"""

from __future__ import annotations

import numpy as np
import pytest

import proto_ref
from proto_ref.compiler.api import check_program
from proto_ref.semantics.motion import Motion
from proto_ref.space.sensors import Environment

from .harness import assert_same_traces

PROGRAMS = [
    "(broadcast (sense 1) (mid))",
    "(mov (flock (mux (sense 2) (tup 1 0) (tup 0 0))))",
    "(grad (distance-to (sense 1)))",
    "(mov (cluster-to (sense 1)))",
    "(mov (nav-grad (sense 2) (sense 1)))",
    "(mov (flock-nav-grad (sense 2) (sense 1)))",
    "(mov (search-and-rescue (sense 2) (sense 3) (sense 1)))",
    "(mov (mux (elect-leader (- (id))) (cluster-to (elect-leader (id))) (tup 0 0)))",
    "(mov (contour-field (distance-to (sense 1)) 8))",
]


def _environment():
    return (Environment()
            .set("sense", lambda p, t: (p[:, 0] < 8).astype(float), index=1)
            .set("sense", lambda p, t: (p[:, 1] > 25).astype(float), index=2)
            .set("sense", lambda p, t: (p[:, 0] > 28).astype(float), index=3))


POSITIONS = np.random.default_rng(7).uniform(0, 36, size=(30, 2))


@pytest.mark.parametrize("text", PROGRAMS)
def test_paper_program_checks_and_compiles(text):
    check_program(proto_ref.parse(text), "sim")


@pytest.mark.parametrize("moving", [False, True], ids=["still", "moving"])
@pytest.mark.parametrize("text", PROGRAMS)
def test_paper_program_vm_equals_reference(text, moving):
    motion = Motion(max_speed=2.0) if moving else None
    n = assert_same_traces(text, POSITIONS, 10.0, 8, environment=_environment(),
                           motion=motion)
    assert n == 8 * len(POSITIONS)
