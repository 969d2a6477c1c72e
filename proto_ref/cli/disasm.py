"""``proto-ref disasm FILE_OR_SCRIPT``: print a script as assembler text.

A ``.proto`` file is compiled first; anything else is read as a script file
(a corrupt or truncated one is reported, exit 65).
"""

from __future__ import annotations

from pathlib import Path

HELP = "disassemble a script file (or compile a .proto and disassemble it)"


def add_arguments(p) -> None:
    p.add_argument("file", help="a .script file, or a .proto program")
    p.add_argument("--no-opt", action="store_true", help="compile without optimisation")
    p.add_argument("--path", action="append", default=[], metavar="DIR",
                   help="extra library directory (repeatable)")


def read_script(file: str):
    from ..io.read import NotRegular, TooLarge, read_bytes
    from ..language.errors import ProtoLoadError, ProtoScriptError, Span
    from ..vm.isa import from_bytes

    p = Path(file)
    try:
        data = read_bytes(p, "script")     # bounded: disasm /dev/zero is refused at once
    except OSError as e:
        raise ProtoLoadError(f"cannot read '{file}': {e.strerror}", Span(str(p))) from None
    except NotRegular as e:
        raise ProtoLoadError(f"cannot read '{file}': {e}", Span(str(p))) from None
    except TooLarge as e:
        raise ProtoLoadError(f"'{file}' is {e}; a script is far smaller", Span(str(p)),
                             hint=e.hint) from None
    try:
        return from_bytes(data, filename=str(p))
    except ProtoScriptError as e:
        msg = e.message
        if msg.startswith(f"{p}: "):
            msg = msg[len(f"{p}: "):]
        raise ProtoScriptError(msg, Span(str(p))) from None


def run(args) -> int:
    from ..compiler.api import compile_program
    from ..vm.isa import disassemble
    from .compile import load_program

    if args.file.endswith(".proto"):
        script = compile_program(load_program(args.file, args.path), optimise=not args.no_opt)
    else:
        script = read_script(args.file)
    print(disassemble(script), end="")
    return 0
