"""Where a SwarmBot run's time goes among the kernel's compiled loops, and
what each loop costs replayed warm.

The side-by-side swarmbot row (``side_by_side.py --paths swarmbot``) times
a whole run; this splits it. A 10^4-device SwarmBot kernel (the bench's
scene, program and environment) runs ``--warm`` rounds, then ``--rounds``
more with the delivery loops (``compiled.arrivals``, ``store_links``), the
table join (``compiled_join.join_runs``) and the VM's ``step`` timed where
they are called: each one's share of the run (the rest is the kernel's
Python and numpy around them) and the store's and join's cost per heard
message and per edge. On a shared machine run it a few times and read
the least.

    python bench/kernel_loops.py --devices 10000 --backend numba

Needs numba (the loops are compiled only there).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import side_by_side as sbs  # noqa: E402


class Timed:
    """``mod.name`` wrapped: the seconds spent in it, its calls and, given
    ``unit(args, result)``, the units (messages, edges) it did."""

    def __init__(self, mod, name, unit=None):
        self.mod, self.name, self.real = mod, name, getattr(mod, name)
        self.seconds, self.calls, self.units, self.unit = 0.0, 0, 0, unit
        setattr(mod, name, self)

    def __call__(self, *args):
        t = time.perf_counter()
        out = self.real(*args)
        self.seconds += time.perf_counter() - t
        self.calls += 1
        if self.unit is not None:
            self.units += self.unit(args, out)
        return out

    def undo(self):
        setattr(self.mod, self.name, self.real)


def main(argv=None) -> int:
    from proto_ref.kernel import compiled, compiled_join
    from proto_ref.kernel.engine import build_kernel
    from proto_ref.language.loader import parse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--devices", type=int, default=10_000)
    ap.add_argument("--warm", type=int, default=20, help="rounds run before timing")
    ap.add_argument("--rounds", type=int, default=40, help="rounds timed")
    ap.add_argument("--backend", default="numba", choices=("numba", "auto"))
    a = ap.parse_args(argv)
    if not compiled.HAVE_NUMBA:
        print("kernel_loops: numba is not installed (the loops are compiled only there)",
              file=sys.stderr)
        return 2
    pos, side = sbs.scene(a.devices, 0)
    kernel = build_kernel(parse(sbs.PROGRAM), sbs.medium_for(pos, side),
                          environment=sbs.environment(), rng=np.random.default_rng(0),
                          platform="swarmbot", record="final", backend=a.backend)
    kernel.run(a.warm)
    # (store_links' outputs: the record and soonest; join_runs': every column)
    store = Timed(compiled, "store_links", unit=lambda args, m: int(args[1]))
    arrivals = Timed(compiled, "arrivals")
    join = Timed(compiled_join, "join_runs", unit=lambda args, end: int(end - args[8]))
    machine = kernel.executor.machine
    vm = Timed(machine, "step")
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        kernel.run(a.warm + a.rounds)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    finally:
        for w in (store, arrivals, join):
            w.undo()
        del machine.step
    print(f"{a.devices} devices, SwarmBot/{a.backend}, rounds {a.warm}..{a.warm + a.rounds}: "
          f"{wall:.3f} s wall, {cpu:.3f} s CPU")
    inside = 0.0
    for label, w in (("store_links", store), ("join_runs", join), ("arrivals", arrivals),
                     ("VM step", vm)):
        inside += w.seconds
        print(f"  {label:12s} {w.seconds:7.3f} s {100 * w.seconds / wall:5.1f} %  ({w.calls} calls)")
    print(f"  {'the rest':12s} {wall - inside:7.3f} s {100 * (wall - inside) / wall:5.1f} %"
          "  (the kernel's Python and numpy around the loops)")
    print(f"  store_links {1e9 * store.seconds / max(1, store.units):.1f} ns a heard message, "
          f"join_runs {1e9 * join.seconds / max(1, join.units):.1f} ns an edge")
    return 0


if __name__ == "__main__":
    sys.exit(main())
