"""The VM alone on CRF distance-to: CPU time per device-round by backend.

Devices uniform in a square sized so that each hears about 15 neighbours;
the VM runs on a minimal synchronous round loop (no kernel: what a round
receives is the previous round's exports gathered by neighbour, counted in
the step), so the figures are the VM's own cost and how flat it is from
small to large batches (its fixed cost per round shows at 10^3). Run:
``python bench/bench_vm.py [--rounds R] [--sizes 1000,10000] [--backend fused numba]``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from proto_ref.compiler.api import compile_program
from proto_ref.language.loader import parse
from proto_ref.runtime import Neighbourhood, RoundInput, take
from proto_ref.vm.backends import available, make_machine

PROGRAM = "(distance-to (< (vlen (coord)) 2))"
NEIGHBOURS = 15


def medium(n: int, rng):
    from scipy.spatial import cKDTree

    radius = 1.0
    side = math.sqrt(n * math.pi * radius ** 2 / NEIGHBOURS)  # ~15 neighbours each
    pts = rng.uniform(0, side, size=(n, 2))
    lists = cKDTree(pts).query_ball_point(pts, radius)
    src = np.concatenate([np.full(len(x), i) for i, x in enumerate(lists)]).astype(np.int64)
    dst = np.concatenate([np.sort(x) for x in lists]).astype(np.int64)
    indptr = np.concatenate([[0], np.cumsum([len(x) for x in lists])]).astype(np.int64)
    lag = np.where(src == dst, 0.0, 1.0)
    lag.flags.writeable = False     # shared between rounds, as the kernel's
    hood = Neighbourhood(n, indptr, src, dst, pts[dst] - pts[src], lag, np.ones(len(src)))
    return pts, hood


def bench(n: int, rounds: int, backend: str = "interp") -> tuple[float, float]:
    """(CPU seconds per device-round inside ``step``, neighbours per device)."""
    rng = np.random.default_rng(0)
    pts, hood = medium(n, rng)
    script = compile_program(parse(PROGRAM))
    machine = make_machine(script, rng, backend=backend)
    coord = tuple(pts[:, k].copy() for k in range(2))

    def sensors(name, args):
        if name == "coord":
            return coord
        if name == "hood-radius":
            return np.full(n, 1.0)
        return np.zeros(n)

    previous: dict = {}
    spent = 0.0
    for k in range(rounds):
        def received(slot, prev=previous):
            got = prev.get(slot)
            if got is None:
                return None
            v, m = got
            return take(v, hood.dst), np.asarray(m)[hood.dst]

        def same(slot, other, prev=previous):
            # what the kernel vouches: two slots exported the same value, same mask
            a, b = prev.get(slot), prev.get(other)
            return a is not None and b is not None and a[0] is b[0] and a[1] is b[1]
        # as the kernel's: new arrays on every call, the two-slot check
        received.fresh, received.same = True, same
        inp = RoundInput(t=float(k), dt=np.full(n, 0.0 if k == 0 else 1.0), hood=hood,
                         sensors=sensors, received=received, first=np.full(n, k == 0))
        c0 = time.process_time()
        previous = machine.step(inp).exports
        spent += time.process_time() - c0
    return spent / (n * rounds), hood.n_edges / n - 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rounds", type=int, default=50)
    ap.add_argument("--sizes", default="1000,10000")
    ap.add_argument("--backend", nargs="+", default=[b for b in available()],
                    help="VM backends to time (default: every one this install runs)")
    args = ap.parse_args()
    for backend in args.backend:
        make_machine(compile_program(parse(PROGRAM)), backend=backend)  # compiled before timing
        for n in (int(s) for s in args.sizes.split(",")):
            per, nbrs = bench(n, args.rounds, backend)
            print(f"CRF distance-to, {backend:>6}, {n:>7} devices, {nbrs:5.1f} neighbours "
                  f"each: {per * 1e9:8.1f} CPU ns per device-round "
                  f"({1 / per:12,.0f} device-rounds per CPU s)")


if __name__ == "__main__":
    main()
