"""The ``proto-ref`` command: one module per verb under ``proto_ref.cli``.

Each verb module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``. ``main`` turns every ``ProtoError`` into a located
diagnostic and exit 65, usage errors into 64, and our own bugs into 70 —
a user never sees a Python traceback for a fault of their program.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys

from ..language.errors import InternalError, ProtoError

# verb name -> module under proto_ref.cli
VERBS = {
    "parse": "parse",
    "check": "check",
    "eval": "eval",
    "compile": "compile",
    "disasm": "disasm",
    "platforms": "platforms",
    "compare": "compare",
    "run": "run",
}

EX_OK, EX_USAGE, EX_DATAERR, EX_SOFTWARE = 0, 64, 65, 70


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse exits 2; sysexits says 64
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise SystemExit(EX_USAGE)


def _available():
    for verb, mod in VERBS.items():
        try:
            yield verb, importlib.import_module(f"{__name__}.{mod}")
        except ModuleNotFoundError as e:
            if e.name and e.name.startswith(f"{__name__}.{mod}"):
                continue  # verb not built yet
            raise


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="proto-ref", description="Proto on robot swarms: reference semantics, "
                "compiler, VM, kernel, and the approximation error between them.")
    sub = p.add_subparsers(dest="verb", metavar="VERB", parser_class=_Parser)
    for verb, mod in _available():
        sp = sub.add_parser(verb, help=getattr(mod, "HELP", ""), description=getattr(mod, "HELP", ""))
        mod.add_arguments(sp)
        sp.set_defaults(_run=mod.run)
    return p


def report_error(err: ProtoError, as_json: bool = False) -> None:
    if as_json:
        print(json.dumps({"ok": False, "diagnostics": [err.to_json()]}, indent=2))
    else:
        print(err.format(), file=sys.stderr)


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "verb", None):
        parser.print_help(sys.stderr)
        return EX_USAGE
    try:
        return int(args._run(args) or 0)
    except ProtoError as err:
        report_error(err, getattr(args, "json", False) is True)
        return EX_DATAERR
    except KeyboardInterrupt:
        print("proto-ref: interrupted", file=sys.stderr)
        return 130
    except (InternalError, RecursionError, MemoryError) as err:
        print(f"proto-ref: internal error: {type(err).__name__}: {err}", file=sys.stderr)
        return EX_SOFTWARE
    except BrokenPipeError:
        return EX_OK


if __name__ == "__main__":  # python -m proto_ref.cli
    raise SystemExit(main())
