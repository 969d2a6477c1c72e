"""The numba backend's group kernels of one steady round, replayed with the
board reads' prefetch hints at several distances (``jit.GROUP_AHEAD``).

A run of the bench's CRF scene (``side_by_side.py``: ideal, numba) is taken
to round 4; the group kernel calls of its fourth round are recorded (the
compiled function's arguments: every batch's own arrays), then each distance's
kernels (0: none, the default) are compiled from ``jit._group_source`` and the
round's calls replayed, distance after distance in alternating order, timing
CPU seconds a round's calls. Each distance's outputs are checked bit for bit
against the first's (a hint changes no value). Hints are compiled into the
lean kernels only (batches of ``jit.LEAN_EDGES`` edges or more).

    python bench/group_kernel.py --size 1000000 --ahead 0 16 32 64 128 --reps 12
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import side_by_side as s  # noqa: E402

from proto_ref.kernel.engine import build_kernel  # noqa: E402
from proto_ref.language.loader import parse  # noqa: E402
from proto_ref.vm.backends import jit  # noqa: E402


def record(n: int) -> list:
    """``(group, presents, by_row, args)`` of every group kernel call of the
    fourth round of the bench's run at ``n`` devices."""
    pos, side = s.scene(n, 0)
    kernel = build_kernel(parse(s.PROGRAM), s.medium_for(pos, side), environment=s.environment(),
                          rng=np.random.default_rng(0), platform="ideal", record="final",
                          backend="numba")
    kernel.run(3)
    calls: list = []
    plain = jit._LazyGroup.variant

    def variant(self, presents, by_row=True):
        fn = plain(self, presents, by_row)

        def spy(*args):
            calls.append((self, presents, by_row, args))
            return fn(*args)
        return spy

    jit._LazyGroup.variant = variant
    try:
        kernel.run(4)
    finally:
        jit._LazyGroup.variant = plain
    return calls


def compiled(calls: list, ahead: int) -> list:
    """Each call's kernel with the hints ``ahead`` edges on (0: none)."""
    kept = jit.GROUP_AHEAD
    jit.GROUP_AHEAD = ahead
    try:
        return [jit.load_kernel(jit._group_source(g.regions, p, b)) for g, p, b, _a in calls]
    finally:
        jit.GROUP_AHEAD = kept


def replay(fns: list, calls: list) -> float:
    """CPU seconds of the round's calls (each group's refold counts zeroed)."""
    spent = 0.0
    for fn, (g, _p, _b, args) in zip(fns, calls):
        for part in g.parts:
            part.counts[:] = 0
        t = time.process_time()
        fn(*args)
        spent += time.process_time() - t
    return spent


def outputs(fns: list, calls: list) -> list:
    """Every call's output rows (bit patterns) after a replay."""
    got = []
    for fn, (g, _p, _b, args) in zip(fns, calls):
        for part in g.parts:
            part.counts[:] = 0
        fn(*args)
        n = args[0].shape[0] - 1
        got.append([a.view(np.uint64).copy() for a in args
                    if isinstance(a, np.ndarray) and a.dtype == np.float64
                    and a.flags.writeable and a.shape[0] == n])
    return got


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1000000)
    ap.add_argument("--ahead", type=int, nargs="+", default=[0, 16, 32, 64, 128])
    ap.add_argument("--reps", type=int, default=12)
    args = ap.parse_args(argv)
    calls = record(args.size)
    lean = sum(1 for _g, p, _b, _a in calls if any(x & 8 for pr in p for x in pr))
    edges = sum(int(a[0][-1]) for _g, _p, _b, a in calls)
    print(f"{args.size} devices: {len(calls)} group kernel calls ({lean} lean), {edges} edges")
    fns = {d: compiled(calls, d) for d in args.ahead}
    first = outputs(fns[args.ahead[0]], calls)
    for d in args.ahead[1:]:
        same = all(np.array_equal(x, y) for a, b in zip(outputs(fns[d], calls), first)
                   for x, y in zip(a, b))
        if not same:
            raise SystemExit(f"ahead {d}: outputs differ from ahead {args.ahead[0]}'s")
    times: dict = {d: [] for d in args.ahead}
    for r in range(args.reps):
        for d in args.ahead if r % 2 == 0 else args.ahead[::-1]:
            times[d].append(replay(fns[d], calls))
    for d in args.ahead:
        ts = sorted(times[d])
        ratio = sorted(b / a for a, b in zip(times[args.ahead[0]], times[d]))
        print(f"  ahead {d:4d}: ms a round least {ts[0] * 1e3:7.2f}  q1 {ts[len(ts) // 4] * 1e3:7.2f}"
              f"  median {ts[len(ts) // 2] * 1e3:7.2f}   / ahead {args.ahead[0]}: median "
              f"{ratio[len(ratio) // 2]:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
