"""Device-rounds per second of the VM for CRF distance-to.

Devices uniform in a square sized so that each hears about 15 neighbours;
the VM runs on the ideal shim's round loop (synchronous, exact). Run:
``python bench/bench_vm.py [--rounds R] [--sizes 1000,10000]``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from proto_ref.compiler.api import compile_program
from proto_ref.language.loader import parse
from proto_ref.runtime import Neighbourhood, RoundInput
from proto_ref.vm.machine import Machine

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
    hood = Neighbourhood(n, indptr, src, dst, pts[dst] - pts[src],
                         np.where(src == dst, 0.0, 1.0), np.ones(len(src)))
    return pts, hood


def bench(n: int, rounds: int) -> tuple[float, float]:
    rng = np.random.default_rng(0)
    pts, hood = medium(n, rng)
    script = compile_program(parse(PROGRAM))
    machine = Machine(script, rng)
    coord = tuple(pts[:, k].copy() for k in range(2))

    def sensors(name, args):
        if name == "coord":
            return coord
        if name == "hood-radius":
            return np.full(n, 1.0)
        return np.zeros(n)

    previous: dict = {}
    t0 = time.perf_counter()
    for k in range(rounds):
        def received(slot, prev=previous):
            got = prev.get(slot)
            if got is None:
                return None
            v, m = got
            return v[hood.dst], np.asarray(m)[hood.dst]
        inp = RoundInput(t=float(k), dt=np.full(n, 0.0 if k == 0 else 1.0), hood=hood,
                         sensors=sensors, received=received, first=np.full(n, k == 0))
        previous = machine.step(inp).exports
    elapsed = time.perf_counter() - t0
    return n * rounds / elapsed, hood.n_edges / n - 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rounds", type=int, default=50)
    ap.add_argument("--sizes", default="1000,10000")
    args = ap.parse_args()
    for n in (int(s) for s in args.sizes.split(",")):
        rate, nbrs = bench(n, args.rounds)
        print(f"CRF distance-to, {n:>6} devices, {nbrs:5.1f} neighbours each: "
              f"{rate:12,.0f} device-rounds/s")


if __name__ == "__main__":
    main()
