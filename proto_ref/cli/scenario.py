"""``proto-ref scenario``: print the default scenario, or a scenario as
``compare`` reads it (a partial file completed by the default, ``--set``
applied), so a newcomer can start from a file that works."""

from __future__ import annotations

import tomllib

HELP = "print the default scenario as TOML, or a scenario completed by it"


def add_arguments(p) -> None:
    p.add_argument("file", nargs="?", metavar="FILE.toml",
                   help="a scenario to complete and validate (omit with --default)")
    p.add_argument("--default", action="store_true",
                   help="print the default scenario (the one compare uses without "
                        "--scenario); start a file from it")
    p.add_argument("--program", metavar="FILE.proto",
                   help="complete the default for this program (its sensors, motion "
                        "when it moves)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="sets",
                   help="override one key, e.g. --set rounds=20 (repeatable)")
    p.add_argument("--path", metavar="DIR", action="append", default=[],
                   help="extra library directory for --program (repeatable)")


def run(args) -> int:
    from ..compare import scenario as S
    from ..compare.derive import apply_sets, complete, default_toml
    from ..compare.tomlout import dump_toml
    from ..language.errors import UsageError

    if args.default == (args.file is not None):
        raise UsageError("give either --default or a scenario FILE.toml", key="--default")
    prog = None
    if args.program:
        from ..compare.runner import load_program

        prog = load_program(args.program, tuple(args.path))[0]
    base_text = default_toml(prog)
    if args.default and not args.sets:
        S.parse_scenario(base_text, "<default scenario>")
        print(base_text, end="")
        return 0
    # validate as compare would, then print the data it reads
    sc = S.load_scenario(None if args.default else args.file, program=prog, sets=args.sets)
    data = tomllib.loads(base_text) if args.default else sc.data   # extends folded in
    data = apply_sets(complete(data, tomllib.loads(base_text)), args.sets)
    print(dump_toml(data), end="")
    return 0
