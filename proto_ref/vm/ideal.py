"""The perfect-kernel shim: the compiled path on an ideal platform.

``run`` compiles the program and drives the VM round by round exactly as
the reference driver (``semantics/reference.py``) drives the interpreter:
every device fires every round at ``t_k = k · period``; ``dt`` is 0 at the
first round and ``period`` after; measurements come exact from
``medium.neighbourhood()``; round ``k`` delivers, losslessly and to every
neighbour (unlimited tables), what each device exported in round ``k−1``,
valid where the device was in the ``nbr``'s domain. So on the same medium,
environment and seed, ``engine="vm", platform="ideal"`` must equal
``engine="reference"`` — the central differential test.
"""

from __future__ import annotations

import sys

import numpy as np

from ..language.errors import PlatformError
from ..runtime import (RoundInput, RoundRecord, Trace, previous_round_receiver,
                       sensor_reader)
from .backends import make_machine

IDEAL_PLATFORMS = ("ideal", "sim")


def run(program, medium, *, rounds: int, environment=None, rng=None, platform: str = "ideal",
        motion=None, record: bool = True, optimise: bool = True, script=None,
        trace=None, trace_out=None, backend=None) -> Trace:
    """Compile ``program`` and run it on ``medium`` with a perfect kernel.

    Args:
        program: a ``core.Program`` (ignored if ``script`` is given).
        medium: a ``Medium`` (the devices).
        rounds: number of rounds (≥ 1).
        environment: a ``space.sensors.Environment`` (default: defaults).
        rng: the generator random primitives draw from.
        platform: ``"ideal"`` (or ``"sim"``, whose kernel is also perfect).
        motion: moves the devices when ``mov`` is actuated (None: never).
        record: keep every round (False: the last only).
        optimise: compile with the optimisation passes.
        script: run this compiled script instead of compiling ``program``.
        trace: device indices whose execution the VM prints.
        trace_out: stream for the trace (default stderr).
        backend: the VM backend (``vm.backends.BACKENDS``; None: the default).

    Returns:
        A ``runtime.Trace`` with engine "vm".
    """
    from ..space.sensors import Environment

    if platform not in IDEAL_PLATFORMS:
        raise PlatformError(f"the perfect-kernel shim runs platforms "
                            f"{', '.join(IDEAL_PLATFORMS)}, not '{platform}' (that needs the "
                            "discrete kernel)", key="platform")
    if rounds < 1:
        raise ValueError("rounds must be at least 1")
    if script is None:
        from ..compiler.api import compile_program

        script = compile_program(program, optimise=optimise)
    environment = environment if environment is not None else Environment()
    rng = rng if rng is not None else np.random.default_rng(0)
    machine = make_machine(script, rng, backend=backend, trace=trace, trace_out=trace_out)
    period = float(getattr(medium, "period", 1.0))
    out_trace = Trace(engine="vm", info={"period": period, "rounds": rounds,
                                         "platform": platform, "script": script})
    previous: dict = {}
    for k in range(rounds):
        t = k * period
        hood = medium.neighbourhood()
        dt = np.full(medium.n, 0.0 if k == 0 else period)
        inp = RoundInput(t=t, dt=dt, hood=hood, sensors=sensor_reader(environment, medium, t),
                         received=previous_round_receiver(previous, hood), first=np.full(medium.n, k == 0))
        if machine.trace:
            print(f"-- round {k} (t = {t:g})", file=machine.trace_out or sys.stderr)
        out = machine.step(inp)
        previous = out.exports
        if motion is not None and "mov" in out.actuators:
            medium = motion.apply(medium, *out.actuators["mov"], period)
        rec = RoundRecord(t=t, value=out.value, positions=np.array(medium.positions),
                          actuators=out.actuators, fired=np.ones(medium.n, dtype=bool),
                          alive=np.ones(medium.n, dtype=bool))
        if record or k == rounds - 1:
            out_trace.rounds.append(rec)
    out_trace.info["medium"] = medium
    out_trace.info["machine"] = machine
    return out_trace
