"""Kernel + VM throughput: device-rounds per second of CRF ``distance-to``.

Devices are placed uniformly in a square sized for about 15 neighbours per
device (range 1 m), the source is the region x < 1; each configuration runs
on ``ideal`` (one synchronous batch per round) and ``swarmbot`` (free-running
clocks batched per scheduler tick, line-of-sight IR with loss and ranging
noise, 32-entry neighbour tables). Peak memory is the tracemalloc peak of
the run (kernel tables, VM stacks, records) divided by the device count.

    python bench/bench_kernel.py            # 10^3, 10^4, 10^5 devices
    python bench/bench_kernel.py --quick    # 10^3 only
"""

from __future__ import annotations

import argparse
import math
import time
import tracemalloc
from types import SimpleNamespace

import numpy as np

from proto_ref.kernel.engine import build_kernel
from proto_ref.language.loader import parse
from proto_ref.space.manifold import Box
from proto_ref.space.sensors import Environment

NEIGHBOURS = 15
RADIUS = 1.0


def medium_for(n: int, rng) -> SimpleNamespace:
    side = math.sqrt(n * math.pi * RADIUS ** 2 / NEIGHBOURS)
    box = Box([0.0, 0.0], [side, side])
    pos = rng.uniform(0.0, side, (n, 2))
    return SimpleNamespace(positions=pos, radius=RADIUS, weights=np.ones(n), manifold=box)


def bench(n: int, platform: str, rounds: int, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    medium = medium_for(n, rng)
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 1.0)
    program = parse("(distance-to (sense 1))")
    tracemalloc.start()
    kernel = build_kernel(program, medium, environment=env, rng=rng, platform=platform,
                          record="final")
    t0 = time.perf_counter()
    trace = kernel.run(rounds)
    elapsed = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    value = trace.final.value
    return {
        "devices": n, "platform": platform, "rounds": rounds,
        "device_rounds_per_s": n * rounds / elapsed, "seconds": elapsed,
        "peak_bytes_per_device": peak / n,
        "batches": kernel.stats["batches"], "messages": kernel.stats["messages"],
        "finite": float(np.isfinite(value).mean()),
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    sizes = [(1000, 20), (10_000, 10), (100_000, 5)]
    if args.quick:
        sizes = sizes[:1]
    print(f"{'devices':>8} {'platform':>9} {'rounds':>6} {'dev-rounds/s':>13} {'s':>7} "
          f"{'peak B/dev':>10} {'batches':>7} {'finite':>6}")
    for n, rounds in sizes:
        for platform in ("ideal", "swarmbot"):
            r = bench(n, platform, rounds)
            print(f"{r['devices']:>8} {r['platform']:>9} {r['rounds']:>6} "
                  f"{r['device_rounds_per_s']:>13.0f} {r['seconds']:>7.2f} "
                  f"{r['peak_bytes_per_device']:>10.0f} {r['batches']:>7} {r['finite']:>6.2f}",
                  flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
