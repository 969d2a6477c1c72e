"""``proto-ref compile FILE -o out.script``: compile a program to a script file."""

from __future__ import annotations

import sys
from pathlib import Path

HELP = "compile a Proto program to a VM script file"


def add_arguments(p) -> None:
    p.add_argument("file", help="the .proto program")
    p.add_argument("-o", "--output", help="script file to write (default FILE with .script)")
    p.add_argument("--no-opt", action="store_true",
                   help="switch off the optimisation passes (folding, pruning, propagation)")
    p.add_argument("--path", action="append", default=[], metavar="DIR",
                   help="extra library directory (repeatable)")
    from .compare import platform_help

    p.add_argument("--platform", default=None,
                   help=platform_help() + "; also check that the script fits its memory")


def load_program(file: str, path) -> object:
    from ..language.errors import ProtoLoadError
    from ..language.loader import load

    if not Path(file).is_file():
        raise ProtoLoadError(f"no such program file '{file}'")
    return load(Path(file), path=tuple(path))


def run(args) -> int:
    from ..compiler import memory
    from ..compiler.api import compile_program
    from ..vm.isa import to_bytes

    from ..io import preflight_file, write_file

    out = Path(args.output) if args.output else Path(args.file).with_suffix(".script")
    preflight_file(out)
    program = load_program(args.file, args.path)
    script = compile_program(program, optimise=not args.no_opt)
    if args.platform:
        memory.fit(script, args.platform, program.span)
    write_file(out, to_bytes(script))   # atomic: a full disk keeps the old script
    print(f"{out}: {len(script.code)} bytes of code, {len(script.constants)} constants, "
          f"{script.header['state']} state slot(s), {script.header['exports']} export slot(s)",
          file=sys.stderr)
    return 0
