"""``proto-ref parse``: print the expanded core program of a file or expression."""

from __future__ import annotations

import json
import sys

from ..language import core
from ..language.loader import file_unit, recursion_headroom, source_unit

HELP = "read and expand a Proto program; print its core form"

EX_USAGE = 64


def add_source_arguments(p) -> None:
    """FILE | -e EXPR, --path DIR (repeatable), --json: shared with ``check``."""
    p.add_argument("file", nargs="?", metavar="FILE", help="a .proto file")
    p.add_argument("-e", "--expr", metavar="EXPR", help="Proto text instead of a file")
    p.add_argument("--path", action="append", default=[], metavar="DIR",
                   help="extra library directory, searched after the current one (repeatable)")
    p.add_argument("--json", action="store_true", help="machine-readable output")


def add_arguments(p) -> None:
    add_source_arguments(p)


def load_unit(args):
    """(Unit, forms) from FILE or -e EXPR, or None after a usage message."""
    if (args.file is None) == (args.expr is None):
        print("proto-ref: give exactly one of FILE or -e EXPR", file=sys.stderr)
        return None
    if args.expr is not None:
        return source_unit(args.expr, filename="<expr>", path=tuple(args.path))
    return file_unit(args.file, path=tuple(args.path))


def defs_json(defs) -> list:
    return [{"name": d.name, "params": list(d.params), "core": core.to_proto(d.body)}
            for d in defs]


def run_on_unit(args, report) -> int:
    """Load the program the arguments name and hand it to ``report`` (with
    room for deep programs); usage errors exit 64."""
    loaded = load_unit(args)
    if loaded is None:
        return EX_USAGE
    unit, _ = loaded
    with recursion_headroom():
        return report(args, unit)


def run(args) -> int:
    return run_on_unit(args, _report)


def _report(args, unit) -> int:
    if args.json:
        print(json.dumps({"ok": True, "file": unit.filename, "defs": defs_json(unit.defs),
                          "main": None if unit.main is None else core.to_proto(unit.main)},
                         indent=2))
        return 0
    parts = [core.pretty(d) for d in unit.defs]
    if unit.main is not None:
        parts.append(core.pretty(unit.main))
    print("\n\n".join(parts))
    if unit.main is None:
        print(f"; {unit.filename} only defines functions: no main expression", file=sys.stderr)
    return 0
