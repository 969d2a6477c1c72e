"""Fingerprints of the discrete path: one hash per scene, to prove a speed-up
changed nothing.

Each scene runs a program on a platform (every platform of the package, with
faults and motion on some) through ``kernel.engine.build_kernel`` and hashes
every round it records: time, value, true positions, who fired, who is
alive, actuators, and the run's message counts. A kernel or VM change that
is meant to be a pure speed-up must leave every hash as it was::

    python bench/fingerprint.py --out /tmp/before.json      # on the old tree
    python bench/fingerprint.py --check /tmp/before.json    # on the new one

``--backend`` chooses the VM backend (every backend must give the same
hashes); ``--only`` runs the scenes whose name contains a string.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import sys
import time

import numpy as np

PLATFORMS = ("ideal", "sim", "mica2", "topobo", "swarmbot", "icreate", "mit2010")

PROGRAMS = {
    "crf": "(distance-to (sense 1))",
    "hood": "(tup (sum-hood 1) (max-hood (nbr (mid))) (int-hood (nbr-range)))",
    "branch": "(if (sense 1) (min-hood+ (nbr (mid))) (sum-hood (nbr-range)))",
    "rep": "(rep x 0 (+ x (* (dt) (rnd 0 1))))",
    "disperse": "(mov (disperse))",
    "leader": "(elect-leader (sense 1))",
}

# (program, platforms, faults, record): motion programs move their bodies
SCENES = [
    *[("crf", p, None, "all") for p in PLATFORMS],
    *[("hood", p, None, "all") for p in ("ideal", "sim", "swarmbot", "topobo")],
    *[("branch", p, None, "all") for p in ("ideal", "mica2", "swarmbot")],
    *[("rep", p, None, "all") for p in ("sim", "icreate")],
    *[("disperse", p, None, "all") for p in ("ideal", "sim", "swarmbot", "icreate")],
    ("leader", "swarmbot", None, "all"),
    *[("crf", p, "faults", "all") for p in ("ideal", "sim", "swarmbot", "mica2")],
    ("disperse", "sim", "faults", "all"),
    *[("crf", p, None, "final") for p in ("ideal", "sim", "swarmbot")],
]

N, SIDE, RADIUS, ROUNDS = 240, 90.0, 15.0, 30


def scene_name(prog, platform, faults, record) -> str:
    return "-".join(x for x in (prog, platform, faults, None if record == "all" else record) if x)


def _faults(seed: int):
    from proto_ref.kernel import faults as K

    rng = np.random.default_rng(seed + 1000)
    return [K.Kill(8.0, devices=tuple(range(0, N, 17))),
            K.Displace(12.0, vector=(6.0, -3.0), region=lambda p: p[:, 0] > 60.0),
            K.Add(15.0, positions=rng.uniform(0.0, SIDE, (12, 2))),
            K.Poke(18.0, sensor="sense", value=1.0, devices=(5, 6, 7), index=1)]


def run_scene(prog, platform, faults, record, seed=0, backend=None, order="auto") -> str:
    from proto_ref.kernel.engine import build_kernel
    from proto_ref.language.loader import parse
    from proto_ref.semantics.medium import Medium
    from proto_ref.space.sensors import Environment
    from proto_ref.vm.backends import using

    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.0, SIDE, (N, 2))
    medium = Medium.from_points(pos, RADIUS, weights="mit")
    env = Environment().set_region("sense", 1, lambda p: p[:, 0] < 20.0)
    with using(backend):
        kernel = build_kernel(parse(PROGRAMS[prog]), medium, environment=env,
                              rng=np.random.default_rng(seed), platform=platform,
                              faults=_faults(seed) if faults else (), record=record,
                              order=order)
        trace = kernel.run(ROUNDS)
    return digest(trace)


def digest(trace) -> str:
    h = hashlib.sha256()

    def put(x):
        if x is None:
            h.update(b"None")
        elif isinstance(x, tuple):
            h.update(b"(")
            for y in x:
                put(y)
            h.update(b")")
        elif isinstance(x, dict):
            for k in sorted(x):
                h.update(str(k).encode())
                put(x[k])
        else:
            a = np.ascontiguousarray(np.asarray(x))
            h.update(str((a.dtype.str, a.shape)).encode())
            h.update(a.tobytes())

    for r in trace.rounds:
        put(float(r.t))
        put(r.value)
        put(r.positions)
        put(r.fired)
        put(r.alive)
        put(r.actuators)
    # (the kernel's numbering, info["order"], is left out: it names how the
    # rows were held, not what the run gave, and the records already say that)
    info = {k: v for k, v in trace.info.items()
            if isinstance(v, (int, float, str)) and k != "order"}
    h.update(json.dumps(info, sort_keys=True, default=str).encode())
    return h.hexdigest()[:24]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", help="write the hashes here (JSON)")
    ap.add_argument("--check", help="compare with the hashes in this file")
    ap.add_argument("--backend", default=None)
    ap.add_argument("--only", default="")
    ap.add_argument("--order", default="auto", choices=("auto", "locality", "given"),
                    help="the kernel's numbering (kernel.locality); 'locality' runs the "
                         "scenes without faults in space order, whose hashes must be the "
                         "user order's where auto would renumber (ideal, no rnd, no motion)")
    args = ap.parse_args(argv)
    expected = json.load(open(args.check)) if args.check else {}
    got, bad = {}, []
    for spec in SCENES:
        name = scene_name(*spec)
        if args.only not in name or (args.order == "locality" and spec[2]):
            continue
        t0 = time.process_time()
        got[name] = run_scene(*spec, backend=args.backend, order=args.order)
        mark = ""
        if name in expected and expected[name] != got[name]:
            bad.append(name)
            mark = "  DIFFERS"
        print(f"{name:>28} {got[name]}  {time.process_time() - t0:6.2f} s{mark}", flush=True)
    if args.out:
        with open(args.out, "w") as f:
            json.dump(got, f, indent=1, sort_keys=True)
    if args.check:
        missing = [k for k in expected if k not in got and args.only in k]
        print(f"{len(got) - len(bad)}/{len(got)} scenes identical" +
              (f"; differ: {', '.join(bad)}" if bad else "") +
              (f"; not run: {', '.join(missing)}" if missing else ""))
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
