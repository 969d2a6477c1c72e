"""Compile time of the largest library program (by core-tree size after
loading), optimised and not. Run: ``python bench/bench_compile.py``."""

from __future__ import annotations

import time

from proto_ref.compiler.api import compile_program
from proto_ref.language import core
from proto_ref.language.loader import parse

# A main expression per library function (the test suite's table).
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from vm.library_calls import CALLS  # noqa: E402


def size(program) -> int:
    return sum(sum(1 for _ in core.walk(d.body)) for d in program.defs) + \
        sum(1 for _ in core.walk(program.main))


def main(repeat: int = 20) -> None:
    programs = {name: parse(src, filename=f"{name}.proto") for name, src in CALLS.items()}
    name = max(programs, key=lambda k: size(programs[k]))
    prog = programs[name]
    for optimise in (True, False):
        compile_program(prog, optimise=optimise)  # warm caches
        t0 = time.perf_counter()
        for _ in range(repeat):
            script = compile_program(prog, optimise=optimise)
        ms = (time.perf_counter() - t0) / repeat * 1e3
        print(f"{name} ({size(prog)} core nodes), optimise={optimise}: {ms:.1f} ms per "
              f"compile, {len(script.code)} bytes of code")


if __name__ == "__main__":
    main()
