"""``proto-ref eval``: run a program and print each device's final value."""

from __future__ import annotations

import argparse
import json
import math

from ..vm.backends import BACKENDS

HELP = "evaluate a Proto expression or file on devices and print the final values"

_SHOWN = 5   # devices listed before the summary when there are many


def add_arguments(p) -> None:
    p.add_argument("source", metavar="EXPR|FILE", help="Proto text or a .proto file")
    from ..api import ENGINES
    from .compare import platform_help

    from .run import _count

    p.add_argument("-n", "--devices", type=_count(1, None), default=None,
                   help="number of devices (default 1, or the scenario's)")
    p.add_argument("--rounds", type=_count(1, None), default=None,
                   help="rounds to run (default 1, or the scenario's)")
    p.add_argument("--engine", default="reference", choices=list(ENGINES),
                   help="engine: reference (the continuous semantics on the devices) or vm "
                        "(compiler, VM and kernel on the platform); default reference")
    p.add_argument("--seed", type=_count(0, 2**64 - 1), default=0,
                   help="random seed, 0 to 2^64-1 (default 0)")
    p.add_argument("--backend", choices=list(BACKENDS), default=None,
                   help="VM backend of the compiled path (--engine vm): auto (default), "
                        "interp (the "
                        "interpreting VM) or fused (the script translated into one "
                        "function per round); all give the same values")
    p.add_argument("--positions", metavar="FILE.csv", help="device positions, columns x,y[,z]")
    p.add_argument("--radius", type=float, help="communication range (default 15)")
    p.add_argument("--platform", default=None,
                   help=platform_help("sim, or the scenario's") + "; used by --engine vm")
    p.add_argument("--scenario", metavar="FILE.toml",
                   help="run on a scenario's manifold, devices, sensors and platform "
                        "(without it, sensors read the default scenario's regions)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="sets",
                   help="override one scenario key (repeatable)")
    p.add_argument("--json", action="store_true", help="print the values as JSON")
    p.add_argument("--trace", type=_device_ids, metavar="DEVICES",
                   help="comma-separated device ids whose execution the VM prints "
                        "(disassembly, to stderr; needs --engine vm)")
    p.add_argument("--watch", type=_device_ids, metavar="DEVICES",
                   help="comma-separated device ids to follow round by round: value, "
                        "probes, neighbours and the exports received from each (either engine)")
    p.add_argument("--probe", action="store_true",
                   help="also print each device's probe channels of the last round")
    p.add_argument("--path", action="append", default=[], metavar="DIR",
                   help="extra library directory (repeatable)")


def _device_ids(text: str) -> list[int]:
    """``"0,3"`` -> [0, 3]; anything else is a usage error (exit 64)."""
    parts = [s.strip() for s in text.split(",")]
    if not all(s.isdigit() for s in parts):
        raise argparse.ArgumentTypeError(
            f"expected comma-separated device ids such as 0,3, got '{text}'")
    return [int(s) for s in parts]


def _fmt(v) -> str:
    from ..runtime import symbol_name

    if isinstance(v, list):
        return "(" + " ".join(_fmt(x) for x in v) + ")"
    name = symbol_name(v) if math.isfinite(v) else None
    if name is not None:
        return f"'{name}"
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return str(int(v)) if v.is_integer() and abs(v) < 1e15 else f"{v:.6g}"


def _json_safe(v):
    from ..runtime import symbol_name

    if isinstance(v, list):
        return [_json_safe(x) for x in v]
    if math.isfinite(v) and symbol_name(v) is not None:
        return {"symbol": symbol_name(v)}
    if math.isfinite(v):
        return v
    return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")


def _summary(values) -> str:
    lines = [f"{i}: {_fmt(v)}" for i, v in enumerate(values[:_SHOWN])]
    lines.append(f"... ({len(values)} devices)")
    scalars = [v for v in values if not isinstance(v, list)]
    finite = [v for v in scalars if math.isfinite(v)]
    if finite:
        lines.append(f"min {_fmt(min(finite))}  mean {_fmt(sum(finite) / len(finite))}  "
                     f"max {_fmt(max(finite))}" +
                     (f"  ({len(scalars) - len(finite)} not finite)"
                      if len(finite) < len(scalars) else ""))
    return "\n".join(lines)


def _warnings(args) -> list[str]:
    """What the scenario leaves undefined for the program (one line each)."""
    from ..api import load_program
    from ..compare import scenario as S
    from ..compare.derive import warnings

    prog = load_program(args.source, path=tuple(args.path))
    return warnings(prog, S.load_scenario(args.scenario, program=prog, sets=args.sets))


def run(args) -> int:
    import sys

    from ..api import evaluate_run

    if args.scenario is not None:
        for line in _warnings(args):
            print(line, file=sys.stderr)
    got = evaluate_run(args.source, devices=args.devices, rounds=args.rounds,
                       engine=args.engine, seed=args.seed, path=tuple(args.path),
                       platform=args.platform, positions=args.positions, radius=args.radius,
                       trace=args.trace, watch=args.watch or (),
                       scenario=args.scenario or "default", sets=tuple(args.sets))
    values = got.values
    if args.json:
        doc = {"ok": True, "values": [_json_safe(v) for v in values]}
        if args.probe:
            doc["probes"] = [{c: _json_safe(v) for c, v in p.items()} for p in got.probes]
        if args.watch:
            doc["watch"] = {str(d): [_json_snapshot(s) for s in snaps]
                            for d, snaps in got.watch.items()}
        print(json.dumps(doc))
        return 0
    if args.watch:
        print(_watch_text(got.watch))
    if args.probe:
        print(_probe_text(values, got.probes))
        return 0
    if len(values) == 1:
        print(_fmt(values[0]))
    elif len(values) <= _SHOWN * 2:
        for i, v in enumerate(values):
            print(f"{i}: {_fmt(v)}")
    else:
        print(_summary(values))
    return 0


def _probe_text(values, probes) -> str:
    """Every device's value and its probe channels of the last round."""
    lines = []
    for i, (value, p) in enumerate(zip(values, probes)):
        chans = "  ".join(f"probe {c} = {_fmt(v)}" for c, v in sorted(p.items()))
        lines.append(f"{i}: {_fmt(value)}  {chans or '(no probe)'}")
    return "\n".join(lines)


def _watch_text(watch: dict) -> str:
    """Each watched device, execution by execution, as indented text."""
    lines = []
    for d in sorted(watch):
        for k, s in enumerate(watch[d]):
            probes = "".join(f"  probe {c} = {_fmt(v)}" for c, v in sorted(s["probes"].items()))
            lines.append(f"device {d}, round {k} (t = {s.get('t', 0.0):g} s): value "
                         f"{_fmt(s['value'])}{probes}")
            nb = s["neighbours"]
            lines.append(f"  neighbours ({len(nb)}): {', '.join(map(str, nb)) or 'none'}")
            for key, got in s["received"].items():
                if all(v == [] for v in got.values()):
                    # a measure's place: its export is presence only (no value)
                    lines.append(f"  present at measure {key}: "
                                 f"{', '.join(str(j) for j in sorted(got))}")
                    continue
                heard = ", ".join(f"{j}: {_fmt(v)}" for j, v in sorted(got.items()))
                lines.append(f"  heard at nbr {key}: {heard}")
    return "\n".join(lines)


def _json_snapshot(s: dict) -> dict:
    return {"t": s.get("t"), "value": _json_safe(s["value"]),
            "probes": {c: _json_safe(v) for c, v in s["probes"].items()},
            "neighbours": s["neighbours"],
            "received": {k: {str(j): _json_safe(v) for j, v in got.items()}
                         for k, got in s["received"].items()}}
