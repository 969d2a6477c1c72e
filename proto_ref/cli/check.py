"""``proto-ref check``: parse, expand, resolve names and check arity; then
the compiler's type and memory-fit checks when the compiler is installed.

Also lists the primitives that break the continuous abstraction (table flag
``continuous=False``: they depend on device count or identity) and reach the
program's output: comparing such an output with the continuum measures the
discretisation choice, not an approximation error.
"""

from __future__ import annotations

import importlib
import json

from ..language import core, primitives
from ..language.core import Prim, Program
from .parse import add_source_arguments, defs_json, run_on_unit

HELP = "check a Proto program: names, arity, forms (and types and memory fit)"

ABSTRACTION_NOTE = ("these depend on device count or identity, so comparing this output "
                    "with the continuum measures the discretisation choice, not an "
                    "approximation error")


def add_arguments(p) -> None:
    add_source_arguments(p)
    from .compare import platform_help

    p.add_argument("--platform", default="sim",
                   help=platform_help("sim") + ", for the memory-fit check")


def non_continuous(unit) -> list:
    """(name, span) of the first use of each non-continuous primitive reachable
    from the output (the main expression and the defs it reaches)."""
    roots = [d.body for d in unit.defs]
    if unit.main is not None:
        roots.append(unit.main)
    found: dict[str, object] = {}
    for root in roots:
        for node in core.walk(root):
            if isinstance(node, Prim) and node.op not in found:
                p = primitives.lookup(node.op)
                if p is not None and not p.continuous:
                    found[node.op] = node.span
    return sorted(found.items(), key=lambda kv: (kv[1].file, kv[1].line, kv[1].column, kv[0]))


def _compiler_api():
    try:
        api = importlib.import_module("proto_ref.compiler.api")
    except ModuleNotFoundError as e:
        if e.name == "proto_ref.compiler.api":
            return None
        raise
    return api


def run(args) -> int:
    return run_on_unit(args, _report)


def _report(args, unit) -> int:
    report = None
    api = _compiler_api()
    if api is not None and unit.main is not None:
        program = Program(unit.defs, unit.main, unit.filename, span=unit.main.span)
        report = api.check_program(program, platform=args.platform)
    flagged = non_continuous(unit)
    if args.json:
        print(json.dumps(_json(unit, flagged, report), indent=2))
    else:
        print(_text(unit, flagged, report))
    return 0


def _text(unit, flagged, report) -> str:
    what = (f"the main expression and {len(unit.defs)} definition(s)"
            if unit.main is not None
            else f"{len(unit.defs)} definition(s) (the file has no main expression)")
    lines = [f"{unit.filename}: ok: checked {what}: names, arity, forms"]
    if flagged:
        names = ", ".join(f"{n} ({s})" for n, s in flagged)
        lines.append(f"non-continuous primitives reaching the output: {names}")
        lines.append(f"  {ABSTRACTION_NOTE}")
    if report is not None:
        lines.append(report.text())
    return "\n".join(lines)


def _json(unit, flagged, report) -> dict:
    return {
        "ok": True,
        "file": unit.filename,
        "defs": defs_json(unit.defs),
        "main": None if unit.main is None else core.to_proto(unit.main),
        "non_continuous": [{"name": n, "file": s.file, "line": s.line, "column": s.column}
                           for n, s in flagged],
        "note": ABSTRACTION_NOTE if flagged else None,
        "compiler": None if report is None else report.to_json(),
    }
