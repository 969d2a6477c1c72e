"""Incremental reference: evaluating only the points whose inputs changed is
evaluating every point, bit for bit.

Claim: on generated programs (library calls, ids and coordinates included)
and small scenarios, with a source that moves mid-run (a sensor of time)
and one that stays put, ``reference.run`` gives the same trace — every
value, actuator and driven mask of every round, same bits — or the same
located error, whether it evaluates the dirty points only (the default,
``semantics/incremental.py``) or every point every round. Programs outside
the incremental path's exact set run whole both ways and pass trivially;
the generator's arithmetic, comparisons, restriction, feedback and
summaries are inside it.
"""

from __future__ import annotations

import numpy as np
from hypothesis import given

import proto_ref
from proto_ref.language.errors import ProtoError
from proto_ref.semantics import incremental, reference
from proto_ref.space.sensors import Environment

from .harness import medium_for, value_bits
from .strategies import Flags, budget, programs, small_scenarios


def _env(width: float, moves_at: int):
    env = Environment()
    env.set_region("sense", 1, incremental.pure(
        lambda p, t: (p[:, 0] < 0.3 * width) if t < moves_at else (p[:, 1] > 0.6 * width)))
    env.set_region("sense", 2, lambda p: p[:, 1] < 0.5 * width)
    return env


def _trace(text, sc, inc: bool):
    try:
        tr = reference.run(proto_ref.parse(text), medium_for(sc.positions(), sc.radius, sc),
                           rounds=sc.rounds, environment=_env(sc.width, sc.rounds // 2),
                           rng=np.random.default_rng(sc.seed), incremental=inc)
    except ProtoError as e:
        return ("error", type(e).__name__, e.message, e.span)
    return [(value_bits(r.value), sorted((k, value_bits(v), m.tobytes())
                                    for k, (v, m) in r.actuators.items()))
            for r in tr.rounds]


@budget(60)
@given(programs(Flags(library=True, ids=True)), small_scenarios(max_devices=50, max_rounds=14))
def test_incremental_reference_is_the_whole_reference(prog, sc):
    """Claim: incremental trace == whole trace, bit for bit (or the same error)."""
    text, _ = prog
    assert _trace(text, sc, True) == _trace(text, sc, False), (
        f"program: {text}\nscenario: {sc.describe()}")
