"""The compiler's entry points: core program → script, and the checker.

Pipeline (each step a function graph → graph; ``graph.check`` after each in
tests): build → inline (always: every call site gets its own state and
export slots) → [propagate, fold, prune when optimising] → infer types →
emit → memory sections.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from ..language import core
from ..language.errors import ProtoError, ProtoTypeError
from ..language.primitives import lookup
from ..vm.isa import Script
from . import graph as G
from . import memory
from . import types as T
from .emit import emit
from .passes.fold import fold
from .passes.inline import inline
from .passes.prune import prune


def lower(program: core.Program, *, optimise: bool = True, on_pass=None) -> G.Graph:
    """The typed, inlined (and optionally optimised) graph of a program.

    ``on_pass(name, graph)`` is called after every pass (tests check there).
    """
    hook = on_pass or (lambda name, g: None)
    g = G.build(program)
    hook("build", g)
    g = inline(g, propagate=optimise)
    hook("inline", g)
    # types first, so a type error is reported on the program as written
    g = T.infer(g)
    hook("types", g)
    _local_output(g)
    if optimise:
        g = fold(g)
        hook("fold", g)
        g = prune(g)
        hook("prune", g)
        g = T.infer(g)
        hook("types", g)
    return g


def type_check(program: core.Program) -> G.Graph:
    """The typed, inlined graph (no optimisation): ``ProtoError`` on a static
    fault. The reference engine calls this too, so both engines reject the
    same ill-typed programs."""
    g = T.infer(inline(G.build(program), propagate=True))
    _local_output(g)
    return g


def _local_output(g: G.Graph) -> None:
    t = g.main.type
    if isinstance(t, (T.FieldT, T.Fn)):
        raise ProtoTypeError(f"the program's value is {t}; a program must produce a local "
                             "value (summarise a field with a hood summary)", g.main.span)


def compile_program(program: core.Program, *, optimise: bool = True) -> Script:
    """Compile a loaded program to a script (``ProtoError`` on a bad program)."""
    return emit(lower(program, optimise=optimise))


@dataclass
class CheckReport:
    """What ``proto-ref check`` reports: output type, memory table, flags."""

    filename: str
    output_type: str
    script: Script
    memory: memory.MemoryTable | None = None
    discontinuous: list = field(default_factory=list)

    def text(self) -> str:
        # `proto-ref check` has already said "ok" and named the primitives that
        # break the continuous abstraction (with their places): not again here
        lines = [f"output type: {self.output_type}",
                 f"script: {len(self.script.code)} bytes, {len(self.script.constants)} "
                 f"constants, {self.script.header.get('state', 0)} state slot(s), "
                 f"{self.script.header.get('exports', 0)} export slot(s)"]
        if self.memory is not None:
            lines.append(self.memory.text())
        return "\n".join(lines)

    def to_json(self) -> dict:
        return {"ok": True, "file": self.filename, "output_type": self.output_type,
                "script_bytes": len(self.script.code), "header": dict(self.script.header),
                "discontinuous": list(self.discontinuous),
                "memory": self.memory.to_json() if self.memory else None}

    def json(self) -> str:
        return json.dumps(self.to_json(), indent=2)


def check_program(program: core.Program, platform: str | None = None) -> CheckReport:
    """Type-check and compile; with a platform, size memory and check the fit.

    Raises ``ProtoTypeError``/``ProtoFitError`` (``ProtoError``) on failure.
    """
    g = lower(program, optimise=True)
    script = emit(g)
    table = memory.fit(script, platform, program.span) if platform else None
    flagged = sorted({n.op for n in G.walk(g.main)
                      if isinstance(n, G.Op) and not lookup(n.op).continuous})
    return CheckReport(program.filename, str(g.main.type), script, table, flagged)


__all__ = ["compile_program", "check_program", "lower", "type_check", "CheckReport", "ProtoError"]
