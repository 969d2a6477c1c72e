"""Two source trees' cost per device-round, alternated slice by slice.

On a shared host the machine's speed drifts minute to minute, so two runs
of ``side_by_side.py`` one after the other can differ by more than the
change between them. Here each tree runs in its own long-lived process
(``PYTHONPATH`` set to the tree), each with the bench's CRF scene built
once; the driver asks them in turn for a slice of rounds (the first one of
each pair alternating), so both see the same minutes. It prints each
tree's CPU microseconds a round (least, first quartile, median) and the
median of the slice-by-slice ratios new / old.

    python bench/alternate.py /tmp/old-tree . --size 1000 --backend numba
    python bench/alternate.py /tmp/old-tree . --size 10000 --rounds 40 --pairs 16

A tree is any checkout of proto-ref (``git worktree add --detach DIR
COMMIT``); this file runs the workers from its own directory, so both
trees time the same scene and program.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

# a worker: the bench's scene and program on the tree its PYTHONPATH names;
# reads a count of rounds per line, answers CPU microseconds a round
_WORKER = r"""
import sys, time
sys.path.insert(1, sys.argv[1])   # (after the tree: its proto_ref, this bench's scene)
import numpy as np
import side_by_side as s
import proto_ref
from proto_ref.kernel.engine import build_kernel
from proto_ref.language.loader import parse
n, backend, platform, cap = int(sys.argv[2]), sys.argv[3], sys.argv[4], int(sys.argv[5])
pos, side = s.scene(n, 0)
medium = s.medium_for(pos, side)
program = parse(s.PROGRAM)

def fresh():
    k = build_kernel(program, medium, environment=s.environment(),
                     rng=np.random.default_rng(0), platform=platform, record="final",
                     backend=backend)
    k.run(2)   # (the first rounds build links and load kernels: not timed)
    return k

kernel, done = fresh(), 2
print("ready", proto_ref.__file__, flush=True)
for line in sys.stdin:
    r = int(line)
    if done + r > cap:   # (a run's records and counts stay bounded)
        kernel, done = fresh(), 2
    t = time.process_time()
    kernel.run(done + r)
    spent = time.process_time() - t
    done += r
    print(spent / r * 1e6, flush=True)
"""


def _start(tree: str, args) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(Path(tree).resolve()))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    # (run in the tree: ``-c`` puts the working directory first on the path,
    # before PYTHONPATH, and the bench's own checkout would be imported)
    p = subprocess.Popen([sys.executable, "-c", _WORKER, str(Path(__file__).resolve().parent),
                          str(args.size), args.backend, args.platform, str(args.cap)],
                         env=env, cwd=str(Path(tree).resolve()), stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True)
    got = p.stdout.readline().split()
    if not got or got[0] != "ready":
        raise SystemExit(f"{tree}: the worker did not start (see its error above)")
    p.imported = got[1]   # (the proto_ref it runs: the tree's own, checked)
    return p


def _ask(p: subprocess.Popen, rounds: int) -> float:
    p.stdin.write(f"{rounds}\n")
    p.stdin.flush()
    return float(p.stdout.readline())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("old")
    ap.add_argument("new")
    ap.add_argument("--size", type=int, default=1000)
    ap.add_argument("--backend", default="numba")
    ap.add_argument("--platform", default="ideal")
    ap.add_argument("--rounds", type=int, default=200, help="rounds a slice")
    ap.add_argument("--pairs", type=int, default=30, help="slices a tree")
    ap.add_argument("--cap", type=int, default=5000, help="rounds before a fresh kernel")
    args = ap.parse_args(argv)
    procs = [_start(args.old, args), _start(args.new, args)]
    times: list = [[], []]
    t0 = time.time()
    try:
        for i in range(args.pairs):
            for j in ((0, 1) if i % 2 == 0 else (1, 0)):
                times[j].append(_ask(procs[j], args.rounds))
    finally:
        for p in procs:
            p.stdin.close()
            p.wait()
    print(f"{args.size} devices, {args.platform}/{args.backend}, {args.pairs} slices of "
          f"{args.rounds} rounds a tree, {time.time() - t0:.0f} s")
    for name, ts, p in zip((args.old, args.new), times, procs):
        print(f"  {name}: {p.imported}")
        ts = sorted(ts)
        print(f"    us/round least {ts[0]:8.1f}  q1 {ts[len(ts) // 4]:8.1f}  "
              f"median {ts[len(ts) // 2]:8.1f}   {args.size / ts[0]:.3f} M device-rounds/CPU s")
    ratios = sorted(b / a for a, b in zip(*times))
    print(f"  new / old, slice by slice: median {statistics.median(ratios):.3f} "
          f"(quartiles {ratios[len(ratios) // 4]:.3f}-{ratios[3 * len(ratios) // 4]:.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
