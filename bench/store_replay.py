"""Delivery's store loop replayed warm on a run's own instants.

``kernel_loops.py`` times ``compiled.store_links`` inside a run, where the
host's drift and the rest of the instant move the figure by tens of per
cent. This captures the loop's arguments over some instants of a 10^4
SwarmBot run (the bench's scene, program and environment), then calls the
loop again on each (its generator put back where it was, into a copy of
the tables), each instant's least time over ``--repeat`` passes: ns a
heard message with the caches as the last call left them ("warm") and
after reading ``--flush`` MiB ("flushed", nearer a run's). The replayed
bounds, range draws and misses are checked against the run's.
A loop's variant can be timed against it by ``--loop module:function``
(same arguments), alternated call by call.

    python bench/store_replay.py --devices 10000
    python bench/store_replay.py --loop mymod:store_links_py
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import side_by_side as sbs  # noqa: E402

# store_links' arguments (after the generator) it writes: the record (7), the
# bounds (9) and its work arrays (14 on); the tables are replayed in a copy
RECORD, SOONEST, WORK = 6, 8, 13


def capture(devices: int, warm: int, instants: int, backend: str):
    """(first record, the captured calls) of ``instants`` store_links calls
    after ``warm`` rounds; each call: the generator's state, its arguments
    (copies of what it writes or what changes between instants), and the
    record and bounds it left."""
    from proto_ref.kernel import compiled
    from proto_ref.kernel.engine import build_kernel
    from proto_ref.language.loader import parse

    pos, side = sbs.scene(devices, 0)
    kernel = build_kernel(parse(sbs.PROGRAM), sbs.medium_for(pos, side),
                          environment=sbs.environment(), rng=np.random.default_rng(0),
                          platform="swarmbot", record="final", backend=backend)
    kernel.run(warm)
    calls, first = [], []
    real = compiled.store_links

    def keep(*args):
        if len(calls) >= instants:
            return real(*args)
        if not first:
            first.append(args[1 + RECORD].copy())
        state = args[0].bit_generator.state
        copied = [a.copy() if isinstance(a, np.ndarray) and i != RECORD else a
                  for i, a in enumerate(args[1:])]
        out = real(*args)
        m = args[1]
        calls.append((state, copied, out, (args[1 + SOONEST].copy(), args[1 + WORK][:m].copy(),
                                           args[-1][:out].copy())))
        return out

    compiled.store_links = keep
    try:
        rounds = warm
        while len(calls) < instants:
            rounds += 1
            kernel.run(rounds)
    finally:
        compiled.store_links = real
    return first[0], calls


def replay(loop, record, calls, flush=None, check=False):
    """Per call the seconds of ``loop`` on it (its generator restored, into
    ``record``); with ``check``, its bounds, range draws and misses are the
    run's."""
    times = []
    for state, args, n_miss, after in calls:
        gen = np.random.Generator(np.random.PCG64())
        gen.bit_generator.state = state
        a = list(args)
        a[RECORD] = record
        a[SOONEST] = a[SOONEST].copy()
        if flush is not None:
            flush.sum()
        t = time.perf_counter()
        got = loop(gen, *a)
        times.append(time.perf_counter() - t)
        assert got == n_miss, "the replayed loop counted other misses than the run's"
        if check:
            m = a[0]
            for want, have in zip(after, (a[SOONEST], a[WORK][:m], a[-1][:got])):
                assert np.array_equal(np.asarray(want).view(np.int64),
                                      np.asarray(have).view(np.int64)), "not the run's bits"
    return times


def main(argv=None) -> int:
    from proto_ref.kernel import compiled

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--devices", type=int, default=10_000)
    ap.add_argument("--warm", type=int, default=20, help="rounds run before capturing")
    ap.add_argument("--instants", type=int, default=40, help="store_links calls captured")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--flush", type=int, default=64, help="MiB read before each flushed call")
    ap.add_argument("--loop", help="module:function, a variant timed against the loop")
    a = ap.parse_args(argv)
    if not compiled.HAVE_NUMBA:
        print("store_replay: numba is not installed (the loop is compiled only there)",
              file=sys.stderr)
        return 2
    first, calls = capture(a.devices, a.warm, a.instants, "numba")
    loops = {"store_links": compiled.store_links}
    if a.loop:
        mod, name = a.loop.split(":")
        loops[a.loop] = compiled._compiled(getattr(importlib.import_module(mod), name),
                                           compiled.is_pcg64(np.random.default_rng(0)))
    heard = sum(args[0] for _s, args, _n, _a in calls)
    flush = np.zeros((a.flush << 20) // 8)
    from proto_ref.kernel.neighbourhood import _aligned

    for loop in loops.values():   # (the run's bits first)
        record = _aligned(first.shape)
        record[...] = first
        replay(loop, record, calls, check=True)
    print(f"{a.devices} devices, {len(calls)} instants, {heard / len(calls):.0f} heard messages "
          f"an instant (least of {a.repeat} passes a call, alternated):")
    best = {(n, f): [np.inf] * len(calls) for n in loops for f in (False, True)}
    records = {n: _aligned(first.shape) for n in loops}   # (huge pages, as the table's)
    for r in records.values():
        r[...] = first
    for _ in range(a.repeat):
        for fl in (False, True):
            for name, loop in loops.items():
                t = replay(loop, records[name], calls, flush if fl else None)
                best[name, fl] = np.minimum(best[name, fl], t).tolist()
    for name in loops:
        w, f = (1e9 * sum(best[name, fl]) / heard for fl in (False, True))
        print(f"  {name:24s} warm {w:6.1f} ns a heard message   "
              f"flushed ({a.flush} MiB) {f:6.1f} ns")
    return 0


if __name__ == "__main__":
    sys.exit(main())
