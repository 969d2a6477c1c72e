"""Side by side: hand-written numpy against each proto-ref path, one process, one run.

Every row times the same update on the same devices and edges:

* ``numpy``      CRF ``distance-to`` hand-vectorised (``np.minimum.reduceat``
  and ``np.maximum.reduceat`` over a CSR edge list), synchronous rounds;
* ``numpy-z``    the same on the devices renumbered in the kernel's space
  order (``kernel.locality``), at the sizes a kernel renumbers by itself:
  the limit of a swarm numbered along space (rows say ``space order``
  where the kernel ran so, and their ratio to it);
* ``ideal``      the VM + kernel on the ideal platform (one batch a round);
* ``sim``        the paper's simulator (random phases, 0.1 s scheduler tick);
* ``swarmbot``   tables, loss, ranging noise, backoff, line of sight;
* ``reference``  the reference interpreter on the devices as its medium;
* ``mobile``     ``(mov (disperse))`` on ideal against its own hand-numpy
  update (neighbours rebuilt every round in both);
* ``fine-mesh``  the reference on a fine mesh (about 200 points per
  neighbourhood) against a hand-numpy CRF on that mesh's edges.

Devices are uniform in a square sized for about 15 neighbours (range 1 m);
the source is the strip x < 1. Times are wall seconds of the rounds only:
placement, edge building and compilation are outside both sides (the
mobile rows include the per-round neighbour rebuild on both sides).
Memory is the process's peak RSS after the row (sizes run ascending, so a
row's figure is an upper bound of what it needed). The hand-numpy result
is checked against ``ideal`` (same values) so the baseline is the real
update, not a cheaper one.

    python bench/side_by_side.py                       # 10^3..10^5, all paths
    python bench/side_by_side.py --sizes 1000 10000 --paths ideal sim
    python bench/side_by_side.py --sizes 1000000 --paths ideal --rounds 100
    python bench/side_by_side.py --json out.json
    python bench/side_by_side.py --paths ideal --backend interp fused

The discrete rows are labelled path/backend and also print the CPU time
spent inside ``Machine.step`` (the VM's share of the row; the rest is the
kernel's).
"""

from __future__ import annotations

import argparse
import json
import math
import platform as _platform
import resource
import sys
import time
from types import SimpleNamespace

import numpy as np

NEIGHBOURS = 15
RADIUS = 1.0
PROGRAM = "(distance-to (sense 1))"
MOBILE = "(mov (disperse))"
PATHS = ("ideal", "sim", "swarmbot", "reference", "mobile", "fine-mesh")


# ------------------------------------------------------------------ scenes

def scene(n: int, seed: int = 0, neighbours: float = NEIGHBOURS):
    rng = np.random.default_rng(seed)
    side = math.sqrt(n * math.pi * RADIUS ** 2 / neighbours)
    pos = rng.uniform(0.0, side, (n, 2))
    return pos, side


def edges(pos, radius=RADIUS):
    """Non-self CSR edges (indptr, dst) and their ranges."""
    from proto_ref.semantics.medium import build_edges

    indptr, src, dst = build_edges(pos, radius, None, memory_limit=1 << 40)
    keep = src != dst
    src, dst = src[keep], dst[keep]
    indptr = np.zeros(len(pos) + 1, dtype=np.int64)
    np.cumsum(np.bincount(src, minlength=len(pos)), out=indptr[1:])
    rng_ = np.linalg.norm(pos[dst] - pos[src], axis=1)
    return indptr, src, dst, rng_


class Timer:
    """Wall and CPU seconds of a block. Ratios use CPU seconds: every path is
    single-threaded, and on a shared machine CPU time is what the work cost
    (wall time also counts the other processes' turns)."""

    def __enter__(self):
        self.w0, self.c0 = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc):
        self.wall = time.perf_counter() - self.w0
        self.cpu = time.process_time() - self.c0
        return False


def peak_rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


# ------------------------------------------------------------- hand numpy

def _seg(reduce, values, indptr, empty):
    """reduceat over CSR runs, ``empty`` where a run has no edge."""
    n = len(indptr) - 1
    out = np.full(n, empty, dtype=values.dtype)
    has = indptr[1:] > indptr[:-1]
    if values.size:
        out[has] = reduce(values, indptr[:-1][has])
    return out


def crf_numpy(indptr, src, dst, rng_, source, rounds, radius=RADIUS, period=1.0):
    """CRF distance-to, synchronous rounds, exactly the library's update.

    ``nbr d`` exports the rep's state as the round found it, so what a
    device receives in round k is its neighbour's estimate of round k - 2."""
    n = len(indptr) - 1
    d = np.full(n, np.inf)
    v = np.zeros(n)
    sent = d
    rise = radius / 12.0
    for k in range(rounds):
        dt = 0.0 if k == 0 else period
        if k == 0:   # nothing received yet: hood+ is empty
            ok = np.zeros(n, dtype=bool)
            best = np.full(n, np.inf)
        else:
            dn = sent[dst] + rng_
            ok = _seg(np.logical_or.reduceat, dn + v[src] * (period + dt) <= d[src],
                      indptr, False)
            best = _seg(np.minimum.reduceat, dn, indptr, np.inf)
        with np.errstate(divide="ignore", invalid="ignore"):
            v_rise = np.float64(radius) / (dt * 12.0)
        sent = d
        nd = np.where(ok, best, d + rise)
        nv = np.where(ok, 0.0, v_rise)
        d = np.where(source, 0.0, nd)
        v = np.where(source, 0.0, nv)
    return d


def disperse_numpy(pos, rounds, radius=RADIUS, period=1.0):
    """``(mov (disperse))`` with MIT weights, neighbours rebuilt every round."""
    from scipy.spatial import cKDTree

    pos = pos.copy()
    n, dim = pos.shape
    ball = math.pi * radius ** 2
    for _ in range(rounds):
        pairs = cKDTree(pos).query_pairs(radius, output_type="ndarray")
        i = np.concatenate([pairs[:, 0], pairs[:, 1]])
        j = np.concatenate([pairs[:, 1], pairs[:, 0]])
        size = np.bincount(i, minlength=n) + 1.0
        w = ball / size
        vec = pos[j] - pos[i]
        r = np.sqrt(np.einsum("ij,ij->i", vec, vec))
        unit = np.divide(vec, r[:, None], out=np.zeros_like(vec), where=r[:, None] > 0)
        f = (w[j] * (r - 0.9 * radius))[:, None] * unit
        total = np.stack([np.bincount(i, f[:, c], minlength=n) for c in range(dim)], 1)
        measure = np.bincount(i, w[j], minlength=n) + w
        pos += period * total / measure[:, None]
    return pos


# ------------------------------------------------------------ proto-ref side

def medium_for(pos, side, weights="mit"):
    from proto_ref.semantics.medium import Medium

    return Medium.from_points(pos, RADIUS, weights=weights, memory_limit=1 << 40)


def environment(x_max=1.0):
    from proto_ref.space.sensors import Environment

    return Environment().set_region("sense", 1, lambda p: p[:, 0] < x_max)


# A run's first rounds build what later rounds keep (links, hoods, ranges,
# the lag board, first touches of big arrays); the rounds after them are the
# marginal cost of a device-round, printed beside the whole run's.
STEADY_FROM = 2


def run_vm(program_text, medium, platform, rounds, seed=0, environment_=None, backend=None,
           instrument=True, order="auto"):
    """(timer, trace, kernel); ``tm.vm_cpu`` is the CPU time inside ``Machine.step``
    (the VM's share; the rest is the kernel's), None where not ``instrument``:
    its two CPU clock reads a step cost ~2.5 us here, ~1 % of a 10^3 round,
    so a row timed in several passes reads them in its first pass only."""
    from proto_ref.kernel.engine import build_kernel
    from proto_ref.language.loader import parse

    kernel = build_kernel(parse(program_text), medium, environment=environment_,
                          rng=np.random.default_rng(seed), platform=platform, record="final",
                          backend=backend, order=order)
    machine = kernel.executor.machine
    inner, spent = machine.step, [0.0, 0]
    if not instrument:
        spent[0] = None

    def step(inp):
        spent[1] += 1
        c0 = time.process_time()
        try:
            return inner(inp)
        finally:
            spent[0] += time.process_time() - c0
    if instrument:
        machine.step = step
    mark = []   # (slowest device's rounds, CPU time) when it first reached STEADY_FROM

    def progress(done, _total):
        if done >= STEADY_FROM and not mark:
            mark.append((done, time.process_time()))
    with Timer() as tm:
        trace = kernel.run(rounds, progress=progress)
    tm.vm_cpu, tm.vm_steps = spent
    tm.steady = None
    if mark and rounds > mark[0][0]:
        done, c = mark[0]
        tm.steady = (rounds - done, tm.c0 + tm.cpu - c)
    return tm, trace, kernel


def run_reference(program_text, medium, rounds, seed=0, environment_=None, motion=None):
    from proto_ref.language.loader import parse
    from proto_ref.semantics import reference

    with Timer() as tm:
        trace = reference.run(parse(program_text), medium, rounds=rounds,
                              environment=environment_, rng=np.random.default_rng(seed),
                              motion=motion, record=False)
    return tm, trace


def _final(trace):
    return np.asarray(trace.final.value, dtype=float)


# ------------------------------------------------------------------- rows

def make_row(base, path, tm, baseline, **extra) -> dict:
    work = base["devices"] * base["rounds"]
    steady = getattr(tm, "steady", None)
    if steady is not None:   # the rounds after STEADY_FROM (run_vm)
        extra = {**extra, "steady_rounds": steady[0], "steady_cpu_seconds": steady[1],
                 "steady_device_rounds_per_cpu_s": base["devices"] * steady[0] / steady[1]}
    return {**base, "path": path, "cpu_seconds": tm.cpu, "wall_seconds": tm.wall,
            "ratio": tm.cpu / baseline.cpu, "wall_ratio": tm.wall / baseline.wall,
            "device_rounds_per_cpu_s": work / tm.cpu, "peak_rss": peak_rss_bytes(), **extra}


def space_ordered(pos):
    """The kernel's space order of ``pos`` (``kernel.locality``) where a
    kernel would take it by itself, else None."""
    from proto_ref.kernel import locality

    if len(pos) < locality.LOCALITY_FROM:
        return None
    return locality.z_order(pos, RADIUS)


def crf_rows(n, rounds, paths, seed, out, backends=("auto",), repeat=1, order="auto"):
    """The CRF rows of ``n`` devices. ``repeat`` passes, each timing every
    row once in turn (numpy first); a row's time is its least CPU time over
    the passes, so another tenant's burst during one pass (a shared host
    moved one program's time by up to 2x between runs) does not decide a
    ratio. Every pass's CPU seconds are kept in the row."""
    pos, side = scene(n, seed)
    indptr, src, dst, rng_ = edges(pos)
    source = pos[:, 0] < 1.0
    base = {"devices": n, "rounds": rounds, "edges": int(len(dst)),
            "neighbours": len(dst) / n}
    runs: dict = {}   # label -> [(timer, extra)] in pass order
    medium = None
    best_np = best_z = None
    # the same update hand-written on the same edges in the kernel's space
    # order (``numpy-z``): the limit of a swarm numbered along space
    ids = space_ordered(pos)
    if ids is not None:
        edges_z = edges(pos[ids])
        source_z = source[ids]

    def emit(label):   # (in the last pass: each row printed as soon as it is timed)
        tm, extra = _least(runs[label])
        if len(runs[label]) > 1:
            extra = {**extra, "cpu_seconds_passes": [t.cpu for t, _e in runs[label]]}
            first = runs[label][0][1]   # (the VM's share: read in the first pass only)
            if "vm_cpu_seconds" in first:
                extra["vm_cpu_seconds"] = first["vm_cpu_seconds"]
                extra["vm_steps"] = first["vm_steps"]
                extra["vm_share_of_pass"] = first["vm_cpu_seconds"] / runs[label][0][0].cpu
        if best_z is not None and label != "numpy":
            extra = {**extra, "ratio_to_numpy_z": tm.cpu / best_z.cpu}
        out.append(make_row(base, label, tm, best_np, **extra))
        report(out[-1])

    passes = max(1, repeat)
    for k in range(passes):
        with Timer() as t_np:
            d_np = crf_numpy(indptr, src, dst, rng_, source, rounds)
        runs.setdefault("numpy", []).append((t_np, {}))
        if ids is not None:
            with Timer() as t_z:
                d_z = crf_numpy(*edges_z, source_z, rounds)
            same = bool(np.array_equal(d_z, d_np[ids]))
            runs.setdefault("numpy-z", []).append((t_z, {"agrees_with_numpy": same}))
        if k == passes - 1:
            best_np = _least(runs["numpy"])[0]
            emit("numpy")
            if ids is not None:
                emit("numpy-z")
                best_z = _least(runs["numpy-z"])[0]
        for path in paths:
            if path not in ("ideal", "sim", "swarmbot", "reference"):
                continue
            if medium is None:
                medium = medium_for(pos, side)
            for backend in (backends if path != "reference" else (None,)):
                label = path if backend is None else f"{path}/{backend}"
                runs.setdefault(label, []).append(
                    _crf_run(path, backend, medium, rounds, seed, d_np, instrument=k == 0,
                             order=order))
                if k == passes - 1:
                    emit(label)


def _least(runs: list) -> tuple:
    """The (timer, extra) of the pass with the least CPU time."""
    return min(runs, key=lambda r: r[0].cpu)


def _crf_run(path, backend, medium, rounds, seed, d_np, instrument=True, order="auto") -> tuple:
    """(timer, extra) of one run of a CRF row; ideal and reference rows
    checked against the hand-numpy result; the VM's share where ``instrument``."""
    env = environment()
    extra = {}
    if path == "reference":
        secs, trace = run_reference(PROGRAM, medium, rounds, seed, env)
    else:
        secs, trace, kernel = run_vm(PROGRAM, medium, path, rounds, seed, env, backend,
                                     instrument, order)
        extra["batches"] = int(kernel.stats["batches"])
        extra["order"] = trace.info["order"]
        extra["backend"] = backend
        if instrument:
            # VM executions: a group of deferred batches runs as one (grouping.py)
            extra["vm_steps"] = int(secs.vm_steps)
            extra["vm_cpu_seconds"] = secs.vm_cpu
    value = _final(trace)
    if path in ("ideal", "reference"):
        diff = np.abs(np.where(np.isfinite(value), value, 0)
                      - np.where(np.isfinite(d_np), d_np, 0))
        extra["agrees_with_numpy"] = bool(diff.max(initial=0) < 1e-9 and
                                          (np.isfinite(value) == np.isfinite(d_np)).all())
    return secs, extra


def mobile_rows(n, rounds, seed, out):
    pos, side = scene(n, seed)
    with Timer() as t_np:
        disperse_numpy(pos, rounds)
    base = {"devices": n, "rounds": rounds}
    out.append(make_row(base, "mobile-numpy", t_np, t_np))
    report(out[-1])
    medium = medium_for(pos, side)
    secs, trace, kernel = run_vm(MOBILE, medium, "ideal", rounds, seed)  # default backend
    out.append(make_row(base, "mobile", secs, t_np))
    report(out[-1])


def fine_mesh_rows(points, rounds, seed, out, per_hood=200.0):
    radius = 10.0
    side = math.sqrt(points * math.pi * radius ** 2 / per_hood)
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.0, side, (points, 2))
    from proto_ref.semantics.medium import Medium

    medium = Medium.from_points(pos, radius, weights="mit", memory_limit=1 << 40)
    indptr, src, dst, rng_ = edges(pos, radius)
    source = pos[:, 0] < radius
    with Timer() as t_np:
        crf_numpy(indptr, src, dst, rng_, source, rounds, radius=radius)
    base = {"devices": points, "rounds": rounds, "edges": int(len(dst)),
            "neighbours": len(dst) / points}
    out.append(make_row(base, "fine-mesh-numpy", t_np, t_np))
    report(out[-1])
    secs, _trace = run_reference(PROGRAM, medium, rounds, seed, environment(radius))
    out.append(make_row(base, "fine-mesh", secs, t_np))
    report(out[-1])


# ------------------------------------------------------------------ output

def report(row) -> None:
    extra = ""
    if "vm_cpu_seconds" in row:
        share = row.get("vm_share_of_pass", row["vm_cpu_seconds"] / row["cpu_seconds"])
        extra += f"  vm {row['vm_cpu_seconds']:.3f} s ({100 * share:.0f}%)"
    if "batches" in row:
        extra += f"  batches {row['batches']}"
    if "vm_steps" in row:
        extra += f" ({row['vm_steps']} VM steps)"
    if "steady_device_rounds_per_cpu_s" in row:
        extra += f"  steady {row['steady_device_rounds_per_cpu_s'] / 1e6:.3f} M"
    if "agrees_with_numpy" in row:
        extra += f"  agrees {row['agrees_with_numpy']}"
    if row.get("order") == "locality":
        extra += "  space order"
    if "ratio_to_numpy_z" in row:
        extra += f"  {row['ratio_to_numpy_z']:.2f}x numpy-z"
    print(f"{row['devices']:>8} {row['rounds']:>5} {row['path']:>16} {row['cpu_seconds']:>9.3f} s "
          f"{row['ratio']:>7.2f}x {row['wall_seconds']:>9.3f} s {row['wall_ratio']:>7.2f}x "
          f"{row['device_rounds_per_cpu_s'] / 1e6:>8.3f} M dev-rnd/s "
          f"{row['peak_rss'] / 2 ** 30:>6.2f} GiB{extra}", flush=True)


# The targets: CPU time / hand numpy, per path and size (None: any size).
TARGETS = (("ideal", (10_000, 100_000), 3.0), ("sim", (10_000, 100_000), 6.0),
           ("swarmbot", (10_000, 100_000), 15.0), ("mobile", (1000, 10_000), 10.0),
           ("fine-mesh", None, 3.0))
FLAT = 0.30   # cost per device-round within +-30 % of one centre, 10^3..10^6


def _kind(label: str) -> tuple:
    """(path, backend) of a row's label ("sim/fused" -> ("sim", "fused"))."""
    path, _, backend = label.partition("/")
    return path, backend or None


def verdicts(rows: list) -> list:
    """One line per target the rows measure: the ratios and whether they hold.

    Flatness: the rates of one path and backend across sizes fit within
    +-FLAT of one centre when max / min <= (1 + FLAT) / (1 - FLAT)."""
    lines = []
    for path, sizes, limit in TARGETS:
        for backend in sorted({_kind(r["path"])[1] or "" for r in rows
                               if _kind(r["path"])[0] == path}):
            got = [r for r in rows if _kind(r["path"]) == (path, backend or None)
                   and (sizes is None or r["devices"] in sizes)]
            if got:
                worst = max(r["ratio"] for r in got)
                each = ", ".join(f"{r['devices']:.0e}: {r['ratio']:.2f}x" for r in got)
                name = path if not backend else f"{path}/{backend}"
                lines.append(f"{name:>16} <= {limit:g}x  {each}  "
                             f"{'met' if worst <= limit else 'NOT met'}")
                if any("ratio_to_numpy_z" in r for r in got):
                    # (against hand numpy in the kernel's space order too)
                    each_z = ", ".join(f"{r['devices']:.0e}: {r['ratio_to_numpy_z']:.2f}x"
                                       for r in got if "ratio_to_numpy_z" in r)
                    lines.append(f"{'':>16}    vs numpy-z  {each_z}")
    for label in dict.fromkeys(r["path"] for r in rows):
        if _kind(label)[0] not in ("ideal",):
            continue
        got = sorted((r for r in rows if r["path"] == label), key=lambda r: r["devices"])
        if len(got) < 2:
            continue
        lines.append(_flat_line(label, got, "device_rounds_per_cpu_s", "whole run"))
        if all("steady_device_rounds_per_cpu_s" in r for r in got):
            lines.append(_flat_line(label, got, "steady_device_rounds_per_cpu_s",
                                    f"rounds after {STEADY_FROM}"))
    return lines


def _flat_line(label: str, got: list, key: str, what: str) -> str:
    """The flatness verdict of one rate (``key``) of rows ``got`` across sizes."""
    rates = [r[key] for r in got]
    spread = max(rates) / min(rates)
    each = ", ".join(f"{r['devices']:.0e}: {x / 1e6:.2f} M" for r, x in zip(got, rates))
    bound = (1 + FLAT) / (1 - FLAT)
    return (f"{label:>16} flat +-{FLAT:.0%} ({what})  {each}  max/min {spread:.2f} "
            f"(<= {bound:.2f}) {'met' if spread <= bound else 'NOT met'}")


def machine() -> dict:
    import os

    info = {"python": sys.version.split()[0], "numpy": np.__version__,
            "platform": _platform.platform(), "cpus": os.cpu_count()}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
        info["load_average"] = os.getloadavg()
    except OSError:
        pass
    return info


def default_rounds(n: int) -> int:
    return {1000: 200, 10_000: 100, 100_000: 20}.get(n, 10 if n >= 1_000_000 else 100)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[1000, 10_000, 100_000])
    ap.add_argument("--paths", nargs="+", choices=PATHS, default=list(PATHS))
    ap.add_argument("--rounds", type=int, default=None, help="rounds (default by size)")
    ap.add_argument("--mobile-sizes", type=int, nargs="+", default=[1000, 10_000])
    ap.add_argument("--mesh-points", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--backend", nargs="+", default=None, metavar="B",
                    help="VM backends of the discrete rows, one row each (default: every "
                         "backend this install runs; see proto_ref.vm.backends)")
    ap.add_argument("--order", choices=("auto", "locality", "given"), default="auto",
                    help="the kernel's numbering of the devices (kernel.locality; "
                         "default auto: space order from LOCALITY_FROM devices)")
    ap.add_argument("--json", default=None, help="write the rows and the machine here")
    ap.add_argument("--repeat", type=int, default=1, metavar="K",
                    help="time the CRF rows in K passes and keep each row's least CPU "
                         "time (for a shared, noisy host)")
    args = ap.parse_args(argv)
    from proto_ref.kernel.allocator import keep_freed_memory
    from proto_ref.vm.backends import available, check

    keep_freed_memory()   # as the kernel does: every row, numpy's too, with one allocator

    backends = tuple(check(b) for b in (args.backend or available()))
    rows: list = []
    print(f"{'devices':>8} {'rnds':>5} {'path':>16} {'cpu':>11} {'ratio':>8} {'wall':>11} "
          f"{'ratio':>8} {'rate (cpu)':>19} {'peak':>10}")
    for n in sorted(args.sizes):
        crf_rows(n, args.rounds or default_rounds(n), args.paths, args.seed, rows, backends,
                 args.repeat, args.order)
    if "mobile" in args.paths:
        for n in sorted(args.mobile_sizes):
            mobile_rows(n, args.rounds or (50 if n <= 1000 else 20), args.seed, rows)
    if "fine-mesh" in args.paths:
        fine_mesh_rows(args.mesh_points, args.rounds or 20, args.seed, rows)
    lines = verdicts(rows)
    if lines:
        print("\ntargets (issue 12; CPU / hand numpy)")
        print("\n".join(lines))
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": machine(), "rows": rows, "targets": lines}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
