"""Graph → script: walk the typed, inlined graph once, in evaluation order.

* an operator becomes its arguments' code followed by one instruction
  naming the primitive (by its kind: PRIM, SENSE, ACT, ...);
* a ``Bind`` stores its value in an environment slot (slots are allocated
  by nesting depth, so the environment section is the deepest nesting);
* ``restrict`` becomes branch code: RESTRICT narrows the active mask and
  jumps over the body when no device is in the domain; UNRESTRICT widens
  it again (a skipped body's value is a constant of the right shape —
  the values outside a domain are never observed);
* each feedback gets a state slot (FEEDBACK … SETSTATE), each ``nbr`` an
  export slot (NBR), and so does each measure (MEASURE): it exports an
  empty value whose arrival says the neighbour is present (the presence
  rule of docs/semantics.md);
* a lambda given to a higher-order primitive becomes an inline function
  body (FUNC jumps over it; the VM calls it from the primitive).

The header records what the machine allocates and, for ``memory.py``, the
size of each section as (scalars, tuples) cell counts.
"""

from __future__ import annotations

import math
import struct

from ..language.core import Symbol
from ..language.errors import NO_SPAN, InternalError
from ..language.primitives import lookup
from ..vm.isa import NO_CONST, OPERANDS, WIDE, Op, Script, encode
from . import graph as G
from . import types as T
from .passes.effects import has_effect

KIND_OPS = {"pointwise": Op.PRIM, "sensor": Op.SENSE, "actuator": Op.ACT,
            "measure": Op.MEASURE, "summary": Op.SUMMARY, "higher": Op.HIGHER,
            "random": Op.RANDOM, "time": Op.TIME}

# A vector whose length is not known statically (coord, nbr-vec) is sized
# as a 3D vector: the largest a medium has.
UNKNOWN_VECTOR_LENGTH = 3


def cells(t) -> tuple[int, int]:
    """(scalars, tuples) a value of type ``t`` occupies (fields: one element)."""
    if isinstance(t, T.FieldT):
        return cells(t.elem)
    if isinstance(t, T.Tup):
        if t.elems is None:
            s, u = cells(t.elem or T.SCALAR)
            return s * UNKNOWN_VECTOR_LENGTH, u * UNKNOWN_VECTOR_LENGTH + 1
        s = u = 0
        for e in t.elems:
            a, b = cells(e)
            s, u = s + a, u + b
        return s, u + 1
    if isinstance(t, T.Fn):
        return 1, 0          # a code address
    return 1, 0


def _add(a, b):
    return (a[0] + b[0], a[1] + b[1])


def _weight(c) -> int:
    # Ranks cell counts by bytes on a 4-byte-float platform (tag + payload).
    return c[0] * 5 + c[1] * 2


def dead_value(t):
    """A constant shaped like a value of ``t`` (NaN leaves), or None."""
    if isinstance(t, T.FieldT):
        return None
    if isinstance(t, T.Tup):
        if t.elems is None:
            return None
        parts = tuple(dead_value(e) for e in t.elems)
        return None if any(p is None for p in parts) else parts
    if isinstance(t, (T.AnyT, T.Fn)):
        return None
    return math.nan


class _Code:
    """A growing code buffer with a span per byte."""

    def __init__(self):
        self.code = bytearray()
        self.spans: list = []

    def emit(self, op: Op, *operands: int, span=NO_SPAN) -> None:
        if op in WIDE and not _narrow_ok(op, operands):
            op = WIDE[op]
        ins = encode(op, *operands)
        self.code += ins
        self.spans.extend([span] * len(ins))

    def extend(self, other: "_Code") -> None:
        self.code += other.code
        self.spans.extend(other.spans)

    def __len__(self):
        return len(self.code)


def _summarised_arg(p, args) -> int | None:
    """Which argument of ``p`` is summarised over the neighbourhood: the
    first of a summary, the last of a neighbourhood fold; None otherwise."""
    if not args:
        return None
    if p.kind == "summary":
        return 0
    if p.kind == "higher" and "hood" in p.name:
        return len(args) - 1
    return None


def _narrow_ok(op: Op, operands) -> bool:
    if op is Op.UNRESTRICT:
        return operands[0] < NO_CONST
    return all(v <= 0xFF for c, v in zip(OPERANDS[op], operands) if c == "b")


class Emitter:
    def __init__(self):
        self.constants: list = []
        self._const_index: dict = {}
        self.prims: list = []
        self._prim_index: dict = {}
        self.n_state = 0
        self.n_exports = 0
        self.state_cells = (0, 0)
        self.export_cells = (0, 0)
        self.env_peak = 0
        self.env_cells_peak = (0, 0)
        self.env_total = (0, 0)
        self.stack_peak = 0
        self.stack_cells_peak = (0, 0)
        self.functions = 0

    # ----------------------------------------------------------- pools
    def const(self, value) -> int:
        key = _const_key(value)
        if key not in self._const_index:
            self._const_index[key] = len(self.constants)
            self.constants.append(value)
        return self._const_index[key]

    def prim(self, name: str) -> int:
        if name not in self._prim_index:
            self._prim_index[name] = len(self.prims)
            self.prims.append(name)
        return self._prim_index[name]

    # ------------------------------------------------------------ walk
    def program(self, main: G.GNode) -> _Code:
        out = _Code()
        stack: list = []
        self.node(main, out, {}, [], stack)
        out.emit(Op.HALT, span=main.span)
        return out

    def _push(self, stack: list, t, base=(0, 0)) -> None:
        stack.append(cells(t))
        self.stack_peak = max(self.stack_peak, len(stack))
        total = base
        for c in stack:
            total = _add(total, c)
        if _weight(total) > _weight(self.stack_cells_peak):
            self.stack_cells_peak = total

    def _enter(self, env: list, c) -> None:
        """Push one binding's cells on the environment (running totals)."""
        self.env_total = _add(self.env_total, c)
        env.append(c)
        self.env_peak = max(self.env_peak, len(env))
        if _weight(self.env_total) > _weight(self.env_cells_peak):
            self.env_cells_peak = self.env_total

    def _leave(self, env: list) -> None:
        c = env.pop()
        self.env_total = (self.env_total[0] - c[0], self.env_total[1] - c[1])

    def node(self, n: G.GNode, out: _Code, slots: dict, env: list, stack: list) -> None:
        s = n.span
        if isinstance(n, G.Const):
            out.emit(Op.LIT, self.const(n.value), span=s)
            self._push(stack, n.type)
        elif isinstance(n, G.Ref):
            out.emit(Op.LOAD, slots[n.name], span=s)
            self._push(stack, n.type)
        elif isinstance(n, G.Bind):
            self.node(n.value, out, slots, env, stack)
            slot = len(env)
            out.emit(Op.STORE, slot, span=s)
            stack.pop()
            # binder names are unique, so one slot map serves every scope;
            # the environment is a stack (memory linear in the bindings)
            slots[n.name] = slot
            self._enter(env, cells(n.value.type))
            self.node(n.body, out, slots, env, stack)
            self._leave(env)
        elif isinstance(n, G.Op):
            self.op(n, out, slots, env, stack)
        elif isinstance(n, G.Restrict):
            self.restrict(n, out, slots, env, stack)
        elif isinstance(n, G.Feedback):
            self.feedback(n, out, slots, env, stack)
        elif isinstance(n, G.Nbr):
            self.node(n.body, out, slots, env, stack)
            e = self.n_exports
            self.n_exports += 1
            self.export_cells = _add(self.export_cells, cells(n.body.type))
            out.emit(Op.NBR, e, span=s)
            stack.pop()
            self._push(stack, n.type)
        elif isinstance(n, G.Lam):
            self.function(n, out, slots, env, stack)
        else:
            raise InternalError(f"emit: unexpected node {n!r} (not inlined?)")

    def op(self, n: G.Op, out, slots, env, stack) -> None:
        p = lookup(n.op)
        lifted = _summarised_arg(p, n.args)
        for i, a in enumerate(n.args):
            self.node(a, out, slots, env, stack)
            if i == lifted and not T.is_field(a.type):
                # a local summarised is a place of the program (its own
                # presence, like a measure): docs/semantics.md §3.2
                out.emit(Op.PRESENT, self.n_exports, span=n.span)
                self.n_exports += 1
        k = self.prim(p.name)
        kind_op = KIND_OPS[p.kind]
        argc = len(n.args)
        if kind_op is Op.ACT:
            out.emit(Op.ACT, k, argc, min(n.depth, 0xFFFF), span=n.span)
        elif kind_op is Op.MEASURE:
            if argc:
                raise InternalError(f"measure {p.name} with arguments")
            # A measure is a place of the program like an nbr: a neighbour
            # is in its field iff its (empty) export for this place arrived.
            e = self.n_exports
            self.n_exports += 1
            out.emit(Op.MEASURE, k, e, span=n.span)
        elif kind_op is Op.PRIM:
            out.emit(Op.PRIM, k, argc, span=n.span)
        else:
            if k > 0xFF:
                raise InternalError("more than 256 distinct non-pointwise primitives")
            out.emit(kind_op, k, argc, span=n.span)
        del stack[len(stack) - argc:]
        self._push(stack, n.type)

    def restrict(self, n: G.Restrict, out, slots, env, stack) -> None:
        self.node(n.domain, out, slots, env, stack)
        stack.pop()
        body = _Code()
        self.node(n.body, body, slots, env, stack)
        stack.pop()
        dead = dead_value(n.type)
        # A body that draws random numbers must run even on an empty domain:
        # the reference draws for every row, so skipping would shift the stream.
        skippable = dead is not None and not has_effect(n.body)
        k = self.const(dead) if skippable else None
        end = _Code()
        if k is None:
            end.emit(Op.UNRESTRICT, NO_CONST, span=n.span)
        else:
            end.emit(Op.UNRESTRICT, k, span=n.span)
        jump = len(body) if skippable else 0
        out.emit(Op.RESTRICT, jump, span=n.span)
        out.extend(body)
        out.extend(end)
        self._push(stack, n.type)

    def feedback(self, n: G.Feedback, out, slots, env, stack) -> None:
        self.node(n.init, out, slots, env, stack)
        s = self.n_state
        self.n_state += 1
        self.state_cells = _add(self.state_cells, cells(n.type))
        out.emit(Op.FEEDBACK, s, span=n.span)
        slot = len(env)
        out.emit(Op.STORE, slot, span=n.span)
        stack.pop()
        slots[n.var] = slot
        self._enter(env, cells(n.type))
        self.node(n.evolve, out, slots, env, stack)
        self._leave(env)
        out.emit(Op.SETSTATE, s, span=n.span)

    def function(self, n: G.Lam, out, slots, env, stack) -> None:
        body = _Code()
        inner = slots
        for p in n.params:
            inner[p] = len(env)
            self._enter(env, cells(T.SCALAR))
        # the caller pushes the arguments in order; the body stores them last first
        for p in reversed(n.params):
            body.emit(Op.STORE, inner[p], span=n.span)
        fstack: list = []
        base = (0, 0)
        for c in stack:
            base = _add(base, c)
        saved_peak = self.stack_peak
        self.stack_peak = 0
        for _ in n.params:
            self._push(fstack, T.SCALAR, base)
        fstack.clear()
        self.node(n.body, body, inner, env, fstack)
        for _ in n.params:
            self._leave(env)
        body.emit(Op.RET, span=n.span)
        self.stack_peak = max(saved_peak, len(stack) + self.stack_peak)
        self.functions += 1
        out.emit(Op.FUNC, len(n.params), len(body), span=n.span)
        out.extend(body)
        self._push(stack, n.type)


def _const_key(v):
    if isinstance(v, tuple):
        return ("T",) + tuple(_const_key(x) for x in v)
    if isinstance(v, Symbol):
        return ("S", v.name)
    return ("F", struct.pack(">d", float(v)))


def emit(g: G.Graph) -> Script:
    """The script of a typed, inlined graph."""
    em = Emitter()
    code = em.program(g.main)
    header = {
        "stack": em.stack_peak,
        "env": em.env_peak,
        "state": em.n_state,
        "exports": em.n_exports,
        "functions": em.functions,
        "stack_scalars": em.stack_cells_peak[0], "stack_tuples": em.stack_cells_peak[1],
        "env_scalars": em.env_cells_peak[0], "env_tuples": em.env_cells_peak[1],
        "state_scalars": em.state_cells[0], "state_tuples": em.state_cells[1],
        "export_scalars": em.export_cells[0], "export_tuples": em.export_cells[1],
    }
    return Script(bytes(code.code), em.constants, em.prims, list(code.spans), header,
                  filename=g.filename)


__all__ = ["emit", "cells", "dead_value"]
