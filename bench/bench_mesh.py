"""Benchmark: build a fine mesh of ~10^5 points at ~200 points per neighbourhood.

Times each stage (points, CSR edges, Voronoi weights, the Neighbourhood
record) and reports peak traced memory (tracemalloc sees numpy's buffers)
and the process's peak RSS.

    python bench/bench_mesh.py [--points 100000] [--per-hood 200] [--dim 2]
"""

from __future__ import annotations

import argparse
import math
import resource
import time
import tracemalloc

import numpy as np

from proto_ref.density import voronoi_weights
from proto_ref.semantics.medium import build_edges
from proto_ref.semantics.mesh import MeshSpec, _points, fine_mesh
from proto_ref.space import Box


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--per-hood", type=float, default=200.0)
    ap.add_argument("--dim", type=int, default=2, choices=(2, 3))
    args = ap.parse_args()

    side = 100.0
    box = Box([0.0] * args.dim, [side] * args.dim)
    # Range giving the requested points per neighbourhood at this count.
    unit = math.pi if args.dim == 2 else 4.0 / 3.0 * math.pi
    r = (args.per_hood * box.measure() / (args.points * unit)) ** (1.0 / args.dim)
    spec = MeshSpec(box, r, args.per_hood)
    rng = np.random.default_rng(0)

    # Timing run (tracemalloc off: it slows allocation-heavy stages).
    t0 = time.perf_counter()
    pts = _points(spec, rng)
    t1 = time.perf_counter()
    indptr, src, dst = build_edges(pts, r)
    t2 = time.perf_counter()
    w = voronoi_weights(pts, r, box)
    t3 = time.perf_counter()
    del indptr, src, dst, w
    t4 = time.perf_counter()
    m = fine_mesh(box, r, points_per_neighbourhood=args.per_hood, rng=np.random.default_rng(0))
    t5 = time.perf_counter()
    hood = m.neighbourhood()
    t6 = time.perf_counter()
    del m, hood

    # Memory run.
    tracemalloc.start()
    m = fine_mesh(box, r, points_per_neighbourhood=args.per_hood, rng=np.random.default_rng(0))
    _, peak_mesh = tracemalloc.get_traced_memory()
    hood = m.neighbourhood()
    _, peak_all = tracemalloc.get_traced_memory()
    tracemalloc.stop()

    inner = np.all((m.positions > r) & (m.positions < side - r), axis=1)
    print(f"dim {args.dim}, range {r:.4f}, {m.n} points, {m.n_edges:,} edges "
          f"({m.n_edges / m.n:.1f} per point; interior mean "
          f"{m.neighbour_counts()[inner].mean():.1f})")
    print(f"  points          {t1 - t0:7.3f} s")
    print(f"  CSR edges       {t2 - t1:7.3f} s")
    print(f"  Voronoi weights {t3 - t2:7.3f} s   (sum {m.weights.sum():.6g}, measure "
          f"{box.measure():.6g})")
    print(f"  fine_mesh total {t5 - t4:7.3f} s")
    print(f"  neighbourhood() {t6 - t5:7.3f} s   ({hood.n_edges:,} edges)")
    print(f"  peak traced memory: fine_mesh {peak_mesh / 2**20:8.1f} MiB, "
          f"+ neighbourhood() {peak_all / 2**20:8.1f} MiB")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"  process peak RSS {rss:8.1f} MiB")


if __name__ == "__main__":
    main()
