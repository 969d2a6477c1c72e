"""The compiler's entry points: core program → script, and the checker.

Pipeline (each step a function graph → graph; ``graph.check`` after each in
tests): build → inline (always: every call site gets its own state and
export slots) → [propagate, fold, prune when optimising] → infer types →
emit → memory sections.
"""

from __future__ import annotations

import json
import sys
import threading
from dataclasses import dataclass, field

from ..language import core
from ..language.errors import ProtoError, ProtoFormError, ProtoTypeError
from ..language.core import Symbol
from ..language.primitives import lookup
from ..runtime import ChannelError, check_sense_channels, probe_channel
from ..vm.isa import Script
from . import graph as G
from . import memory
from . import types as T
from .emit import emit
from .passes.fold import fold
from .passes.inline import inline
from .passes.prune import prune


# The deepest graph the passes take. A graph is deeper than the core tree it
# comes from: every binding of a let* nests one Bind, and inlining puts a
# def's body under its call site. The reader bounds source nesting
# (reader.MAX_DEPTH) and the expander core nesting (loader.MAX_CORE_DEPTH);
# this bound leaves room for thousands of let bindings on top of those.
MAX_GRAPH_DEPTH = 20_000

# The passes recurse a few Python frames per graph level; they run on a
# thread of their own whose stack and recursion limit hold MAX_GRAPH_DEPTH
# levels (the main thread's 8 MB and 1,000 frames do not).
_FRAMES_PER_LEVEL = 8
_STACK_BYTES = 512 * 1024 * 1024
_local = threading.local()


def deep(fn, span=None):
    """``fn()`` with recursion headroom for a graph of ``MAX_GRAPH_DEPTH``
    levels; a RecursionError all the same becomes a located ProtoFormError."""
    if getattr(_local, "deep", False):
        return fn()
    box: dict = {}

    def target():
        _local.deep = True
        try:
            box["value"] = fn()
        except BaseException as e:  # noqa: BLE001 - re-raised on the caller's thread
            box["error"] = e
        finally:
            _local.deep = False

    old_limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old_limit, MAX_GRAPH_DEPTH * _FRAMES_PER_LEVEL + 2000))
    try:
        try:
            old_size = threading.stack_size(_STACK_BYTES)
        except (ValueError, RuntimeError):     # no settable thread stacks here
            old_size = None
        try:
            worker = threading.Thread(target=target, name="proto-ref-compiler", daemon=True)
            worker.start()
        except RuntimeError:                   # cannot start a thread: run here,
            sys.setrecursionlimit(max(old_limit, 10_000))  # with the loader's room
            target()
            worker = None
        finally:
            if old_size is not None:
                threading.stack_size(old_size)
        if worker is not None:
            worker.join()
    finally:
        sys.setrecursionlimit(old_limit)
    if "error" in box:
        e = box.pop("error")
        if isinstance(e, RecursionError):
            raise ProtoFormError("program nested too deeply to compile", span,
                                 hint="split deep expressions with let or def") from None
        raise e
    return box["value"]


def check_depth(g: G.Graph, stage: str) -> None:
    """Refuse a graph deeper than ``MAX_GRAPH_DEPTH`` (counted iteratively),
    at its deepest node, before any recursive pass walks it."""
    stack = [(g.main, 1)]
    while stack:
        n, d = stack.pop()
        if d > MAX_GRAPH_DEPTH:
            where = f" {stage}" if stage else ""
            raise ProtoFormError(f"the program nests more than {MAX_GRAPH_DEPTH:,} levels "
                                 f"deep{where}", n.span,
                                 hint="split deep expressions and long let* chains with def")
        stack.extend((c, d + 1) for c in G.children(n))


def lower(program: core.Program, *, optimise: bool = True, on_pass=None) -> G.Graph:
    """The typed, inlined (and optionally optimised) graph of a program.

    ``on_pass(name, graph)`` is called after every pass (tests check there).
    """
    return deep(lambda: _lower(program, optimise, on_pass), program.span)


def _lower(program: core.Program, optimise: bool, on_pass) -> G.Graph:
    hook = on_pass or (lambda name, g: None)
    g = build(program)
    hook("build", g)
    g = inline(g, propagate=optimise)
    check_depth(g, "once its calls are inlined")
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
    def run():
        g = inline(build(program), propagate=True)
        check_depth(g, "once its calls are inlined")
        g = T.infer(g)
        _local_output(g)
        return g
    return deep(run, program.span)


def build(program: core.Program) -> G.Graph:
    g = G.build(program)
    check_depth(g, "")
    for lam in g.defs.values():
        check_depth(G.Graph({}, lam), "in a definition")
    return g


def _local_output(g: G.Graph) -> None:
    t = g.main.type
    if isinstance(t, (T.FieldT, T.Fn)):
        raise ProtoTypeError(f"the program's value is {t}; a program must produce a local "
                             "value (summarise a field with a hood summary)", g.main.span)


def compile_program(program: core.Program, *, optimise: bool = True) -> Script:
    """Compile a loaded program to a script (``ProtoError`` on a bad program)."""
    return deep(lambda: emit(lower(program, optimise=optimise)), program.span)


def _lower_and_emit(program):
    g = lower(program, optimise=True)
    return g, emit(g)


@dataclass
class CheckReport:
    """What ``proto-ref check`` reports: output type, memory table, flags."""

    filename: str
    output_type: str
    script: Script
    memory: memory.MemoryTable | None = None
    discontinuous: list = field(default_factory=list)
    # (message, span) of faults certain wherever the node is evaluated
    faults: list = field(default_factory=list)

    def text(self) -> str:
        # `proto-ref check` has already said "ok" and named the primitives that
        # break the continuous abstraction (with their places): not again here
        lines = [f"output type: {self.output_type}",
                 f"script: {len(self.script.code)} bytes, {len(self.script.constants)} "
                 f"constants, {self.script.header.get('state', 0)} state slot(s), "
                 f"{self.script.header.get('exports', 0)} export slot(s)"]
        for message, span in self.faults:
            lines.append(f"warning: {span}: {message} (a runtime error wherever this "
                         "is evaluated, on both engines)")
        if self.memory is not None:
            lines.append(self.memory.text())
        return "\n".join(lines)

    def to_json(self) -> dict:
        return {"ok": True, "file": self.filename, "output_type": self.output_type,
                "script_bytes": len(self.script.code), "header": dict(self.script.header),
                "discontinuous": list(self.discontinuous),
                "faults": [{"message": m, "file": sp.file, "line": sp.line,
                            "column": sp.column} for m, sp in self.faults],
                "memory": self.memory.to_json() if self.memory else None}

    def json(self) -> str:
        return json.dumps(self.to_json(), indent=2)


def check_program(program: core.Program, platform: str | None = None) -> CheckReport:
    """Type-check and compile; with a platform, size memory and check the fit.

    Raises ``ProtoTypeError``/``ProtoFitError`` (``ProtoError``) on failure.
    """
    g, script = deep(lambda: _lower_and_emit(program), program.span)
    table = memory.fit(script, platform, program.span) if platform else None
    flagged = sorted({n.op for n in G.walk(g.main)
                      if isinstance(n, G.Op) and not lookup(n.op).continuous})
    return CheckReport(program.filename, str(g.main.type), script, table, flagged,
                       static_faults(g))


def static_faults(g: G.Graph) -> list:
    """Channel faults the program's constants make certain: ``(sense 7)``,
    ``(probe v 0.5)``. They are warnings, not errors: the node may sit in a
    branch that never runs, and where it runs both engines raise the same
    located error."""
    found = []
    for n in G.walk(g.main):
        if not isinstance(n, G.Op):
            continue
        arg = (n.args[0] if n.op == "sense" and n.args else
               n.args[1] if n.op == "probe" and len(n.args) == 2 else None)
        if not isinstance(arg, G.Const) or isinstance(arg.value, (tuple, Symbol)):
            continue
        try:
            (check_sense_channels if n.op == "sense" else probe_channel)(arg.value)
        except ChannelError as e:
            found.append((str(e), n.span))
    return sorted(found, key=lambda f: (f[1].file, f[1].line, f[1].column))


__all__ = ["compile_program", "check_program", "lower", "type_check", "CheckReport", "ProtoError"]
