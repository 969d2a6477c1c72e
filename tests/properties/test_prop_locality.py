"""The kernel's numbering: a swarm run in space order is the user's run.

Claim: on generated programs (the typed generator with library calls and
``mid``; the untyped mixed-shape one) on the ideal platform, a kernel whose
rows are in space order (``order="locality"``, kernel/locality.py) gives
the trace of the user's numbering exactly: every value, position and fired
mask of every round, same bits, or the same located error. Auto takes that
order by itself from ``LOCALITY_FROM`` devices wherever this holds.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given

import proto_ref
from proto_ref.kernel import engine
from proto_ref.language.errors import ProtoError

from .harness import medium_for, value_bits
from .strategies import Flags, budget, programs, small_scenarios
from .test_prop_mixed_shapes import mixed


def _trace(text, sc, order):
    try:
        tr = engine.run(proto_ref.parse(text), medium_for(sc.positions(), sc.radius, sc),
                        rounds=sc.rounds, rng=np.random.default_rng(sc.seed),
                        platform="ideal", record="all", order=order)
    except ProtoError as e:
        return ("error", type(e).__name__, e.message, e.span)
    return [(value_bits(r.value), r.positions.tobytes(), r.fired.tobytes()) for r in tr.rounds]


@budget(40)
@given(programs(Flags(library=True, ids=True)), small_scenarios(max_devices=60))
def test_space_order_is_the_users_numbering(prog, sc):
    """Claim: trace in space order == trace in the user's order, bit for bit."""
    text, _ = prog
    assert _trace(text, sc, "locality") == _trace(text, sc, "given"), text


@budget(25)
@given(mixed(), small_scenarios(max_devices=40))
def test_space_order_is_the_users_numbering_on_mixed_shapes(text, sc):
    """Claim: the same on the untyped generator's unequal tuples, constant
    tests and scalars for vectors (values or the same located error)."""
    assert _trace(text, sc, "locality") == _trace(text, sc, "given"), text
