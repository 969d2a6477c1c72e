"""Benchmark: 100 rounds of distance-to on a fine mesh of 10^5 points.

About 200 points per neighbourhood (the default fine mesh). Reports the
mesh build time, the wall time of the rounds, peak memory (tracemalloc of
numpy allocations and the process's max RSS), and edge evaluations per
second (edges of the neighbourhood × rounds / wall time).

    python bench/bench_reference.py [--points 100000] [--rounds 100]
        [--per-hood 200] [--program simple|crf]
"""

from __future__ import annotations

import argparse
import math
import resource
import time
import tracemalloc

import numpy as np

PROGRAMS = {
    "crf": "(distance-to (< (vlen (coord)) (* 2 (hood-radius))))",
    "simple": "(simple-distance-to (< (vlen (coord)) (* 2 (hood-radius))))",
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--rounds", type=int, default=100)
    ap.add_argument("--per-hood", type=float, default=200.0)
    ap.add_argument("--radius", type=float, default=10.0)
    ap.add_argument("--program", choices=sorted(PROGRAMS), default="crf")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    from proto_ref.language.loader import parse
    from proto_ref.semantics import reference
    from proto_ref.semantics.mesh import fine_mesh
    from proto_ref.space.manifold import Box

    # A square whose area holds `points` at `per-hood` points per range disk.
    side = math.sqrt(args.points * math.pi * args.radius ** 2 / args.per_hood)
    box = Box([-side / 2, -side / 2], [side / 2, side / 2])
    rng = np.random.default_rng(args.seed)

    tracemalloc.start()
    t0 = time.perf_counter()
    medium = fine_mesh(box, args.radius, points_per_neighbourhood=args.per_hood, rng=rng)
    hood = medium.neighbourhood()
    t_mesh = time.perf_counter() - t0
    edges = hood.n_edges
    program = parse(PROGRAMS[args.program])

    t0, cpu0 = time.perf_counter(), time.process_time()
    trace = reference.run(program, medium, rounds=args.rounds, rng=rng, record=False)
    t_run, cpu_run = time.perf_counter() - t0, time.process_time() - cpu0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024

    d = np.asarray(trace.final.value)
    finite = np.isfinite(d)
    print(f"program            {args.program}: {PROGRAMS[args.program]}")
    print(f"mesh               {medium.n} points, {edges} edges "
          f"({edges / medium.n:.0f} per neighbourhood), built in {t_mesh:.1f} s")
    print(f"rounds             {args.rounds} in {t_run:.1f} s "
          f"({t_run / args.rounds * 1000:.0f} ms per round)")
    print(f"cpu time           {cpu_run:.1f} s ({cpu_run / t_run:.0%} of wall: the rest is "
          "waiting for a core)")
    print(f"edge evaluations   {edges * args.rounds / t_run:.3g} per second "
          f"({edges * args.rounds / cpu_run:.3g} per cpu second), in "
          f"{trace.info['blocks']} blocks")
    print(f"peak memory        {peak / 2**20:.0f} MiB traced, {rss_mb:.0f} MiB max RSS")
    print(f"result             {finite.mean():.1%} finite, max {d[finite].max():.1f} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
