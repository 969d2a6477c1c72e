"""The synchronous driver: the reference run of a program on a Medium.

Round timing (the contract the discrete path's ideal platform reproduces):

* Every point fires in every round; round ``k`` (k = 0, 1, ...) happens at
  time ``t_k = k · period`` (``period`` is the medium's, 1 s by default).
* ``dt`` is 0 at a point's first evaluation (round 0) and ``period`` after.
* In round ``k`` a point x evaluates the whole program once. For an
  ``nbr e`` it sees its own value of ``e`` computed in this same round on
  the self edge, and for every other neighbour y in its *current*
  neighbourhood N_k(x) the value of ``e`` that y exported in round ``k−1``
  — present only if y was in the domain of that ``nbr`` in round ``k−1``.
  In round 0 nothing has been received: only the self edge is present.
* ``nbr-lag`` is therefore ``period`` on every edge except the self edge
  (0); ``nbr-range``/``nbr-vec`` are exact and measured at the positions
  of round ``k`` (before that round's motion).
* Sensors are read at the positions and time of round ``k``.
* After the round, the actuators are resolved (conflict rule in
  ``interpret.py``); if the program drove ``mov`` and a ``Motion`` is
  given, the points move for one period and the medium (weights,
  neighbourhoods) is rebuilt for round ``k+1``. Points keep their indices,
  so exports of round ``k`` still reach round ``k+1`` by index.

The trace records, for each round, the program's value at every point,
the positions after the round, and the resolved actuators.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..runtime import RoundInput, RoundRecord, Trace
from .interpret import Evaluator
from .values import take


@dataclass(frozen=True)
class MediumInfo:
    """What a sensor environment may know about the medium it is read on."""

    radius: float
    weights: np.ndarray
    dim: int
    n: int


def _medium_info(medium) -> MediumInfo:
    return MediumInfo(radius=float(medium.radius), weights=np.asarray(medium.weights),
                      dim=int(medium.dim), n=int(medium.n))


def _receiver(previous: dict, hood):
    """``received(key)`` for round k from the exports of round k−1."""
    def received(key):
        got = previous.get(key)
        if got is None:
            return None
        values, mask = got
        return take(values, hood.dst), np.asarray(mask)[hood.dst]
    received.fresh = True   # new arrays each call: the evaluator may write them
    return received


def _sensor_reader(environment, medium, t: float):
    positions = np.asarray(medium.positions)
    index = np.arange(medium.n)
    info = _medium_info(medium)

    def sensors(name, args):
        return environment.values(name, args, positions, t, index, info)
    return sensors


def run(program, medium, *, rounds: int, environment=None, rng=None, motion=None,
        record: bool = True) -> Trace:
    """Run ``program`` synchronously on ``medium`` for ``rounds`` rounds.

    Args:
        program: a ``core.Program``.
        medium: a ``Medium`` (fine mesh or device set).
        rounds: number of rounds (≥ 1).
        environment: a ``space.sensors.Environment`` (default: all defaults).
        rng: the generator random primitives draw from.
        motion: a ``motion.Motion`` that moves the points when ``mov`` is
            actuated (None: points never move).
        record: keep every round in the trace (False keeps the last only).

    Returns:
        A ``runtime.Trace`` with engine "reference".
    """
    from ..space.sensors import Environment

    if rounds < 1:
        raise ValueError("rounds must be at least 1")
    environment = environment if environment is not None else Environment()
    rng = rng if rng is not None else np.random.default_rng(0)
    evaluator = Evaluator(program, rng)
    period = float(getattr(medium, "period", 1.0))
    trace = Trace(engine="reference", info={"period": period, "rounds": rounds})
    previous: dict = {}
    hood = None
    for k in range(rounds):
        t = k * period
        if hood is None:   # rebuilt only when the points have moved
            hood = medium.neighbourhood()
        dt = np.full(medium.n, 0.0 if k == 0 else period)
        inp = RoundInput(t=t, dt=dt, hood=hood, sensors=_sensor_reader(environment, medium, t),
                         received=_receiver(previous, hood),
                         first=np.full(medium.n, k == 0))
        out = evaluator.step(inp)
        previous = out.exports
        if motion is not None and "mov" in out.actuators:
            moved = motion.apply(medium, *out.actuators["mov"], period)
            if moved is not medium:
                medium, hood = moved, None
        rec = RoundRecord(t=t, value=out.value, positions=np.array(medium.positions),
                          actuators=out.actuators, fired=np.ones(medium.n, dtype=bool),
                          alive=np.ones(medium.n, dtype=bool))
        if record or k == rounds - 1:
            trace.rounds.append(rec)
    trace.info["medium"] = medium
    return trace
