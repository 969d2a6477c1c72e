"""The ``proto-ref`` command: one module per verb under ``proto_ref.cli``.

Each verb module defines ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``. ``main`` turns every ``ProtoError`` into a located
diagnostic and exit 65 (an output that cannot be written: 73 cannot create,
74 input/output error), usage errors into 64, and our own bugs into 70 —
a user never sees a Python traceback for a fault of their program.
"""

from __future__ import annotations

import argparse
import importlib
import json
import re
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
    "scenario": "scenario",
    "sweep": "sweep",
    "budget": "budget",
}

EX_OK, EX_USAGE, EX_DATAERR, EX_SOFTWARE = 0, 64, 65, 70


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse exits 2; sysexits says 64
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        hint = suggestion(message, self)
        if hint:
            print(f"  hint: {hint}", file=sys.stderr)
        raise SystemExit(EX_USAGE)


def _option_strings(parser) -> list[str]:
    """Every flag of a parser and of its verbs' parsers."""
    out = []
    for action in parser._actions:
        out += [o for o in action.option_strings if o.startswith("--")]
        for sub in getattr(action, "choices", None) or {}:
            if isinstance(action.choices, dict) and isinstance(action.choices[sub],
                                                               argparse.ArgumentParser):
                out += _option_strings(action.choices[sub])
    return out


def suggestion(message: str, parser) -> str | None:
    """'did you mean --scenario?' for a mistyped flag (close matches only)."""
    import difflib

    m = re.search(r"unrecognized arguments: (.*)", message)
    if not m:
        return None
    flags = sorted(set(_verb_flags(parser)))
    hints = []
    for word in m.group(1).split():
        if not word.startswith("--"):
            continue
        close = difflib.get_close_matches(word.split("=")[0], flags, n=2, cutoff=0.6)
        if close:
            hints.append(f"{word}: did you mean {' or '.join(close)}?")
    return "; ".join(hints) or None


def _verb_flags(parser) -> list[str]:
    """The flags of the verb on the command line (all verbs' if unknown)."""
    verb = _CURRENT.get("verb")
    for action in parser._actions:
        if isinstance(getattr(action, "choices", None), dict) and verb in action.choices:
            return _option_strings(action.choices[verb])
    return _option_strings(parser)


_CURRENT: dict = {}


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
    from .. import __version__

    p.add_argument("--version", action="version", version=f"proto-ref {__version__}")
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


def is_usage_error(err: ProtoError) -> bool:
    key = getattr(err, "key", None) or ""
    return key.startswith("-") or getattr(err, "usage", False)


def main(argv=None) -> int:
    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    _CURRENT["verb"] = next((a for a in argv if not a.startswith("-")), None)
    args = parser.parse_args(argv)
    if not getattr(args, "verb", None):
        parser.print_help(sys.stderr)
        return EX_USAGE
    try:
        from ..vm.backends import using

        from .compare import program_from_scenario

        program_from_scenario(args)
        with using(getattr(args, "backend", None)):
            return int(args._run(args) or 0)
    except ProtoError as err:
        report_error(err, getattr(args, "json", False) is True)
        if hasattr(err, "exit_code"):       # an output that cannot be written: 73/74
            return err.exit_code
        # a bad flag value (its key is the flag) or a file of the wrong kind
        # is a usage error, not a fault in a program or scenario file
        return EX_USAGE if is_usage_error(err) else EX_DATAERR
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
