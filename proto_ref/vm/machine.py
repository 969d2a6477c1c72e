"""The Proto stack VM: one script executed for a batch of devices at once.

Every stack slot holds a tagged value (``vm.values``) whose rows are the
batch's devices — or, for a field, the batch's neighbourhood edges — so one
instruction is one numpy operation for all devices. Restriction narrows the
*active mask*: the instructions of a restricted body still compute every
row (rows outside the mask are never exported, stored or actuated), and
RESTRICT jumps over the body when no device of the batch is in the domain.

The machine sees no source and no graph: only the script, and the round's
``runtime.RoundInput`` from its driver (the ideal shim, or the kernel):

* ``inp.hood`` — the batch's neighbourhood (edge arrays in CSR order);
* ``inp.dt`` / ``inp.first`` — time since each device's previous round;
* ``inp.sensors(name, args)`` — sensor readings over the batch;
* ``inp.received(slot)`` — ``(values over edges, valid over edges)`` of an
  export slot as last received from each neighbour (or None).

It writes back a ``runtime.RoundOutput`` (value, exports by slot, resolved
actuators) and keeps the feedback state of the batch in ``self.state``
(``BatchState``: slot → (value over rows, mask of rows in the feedback's
domain)); a driver whose batches change (the kernel) swaps it per batch.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np

from ..language import primitives as _primitives
from ..language.errors import (InternalError, ProtoArityError, ProtoError, ProtoFormError,
                               ProtoRuntimeError, ProtoScriptError, ProtoTypeError)
from ..runtime import (Actuation, ChannelError, RoundInput, RoundOutput, mux_validity,
                       probe_channel, resolve_actuations)
from . import isa
from .isa import Op
from .verify import verify
from .values import (FieldValue, Function, assign, assign_in_place, constant, describe, lift,
                     rows, scatter, select, take, truth, zeros_like)

_ShapeError = getattr(_primitives, "PrimitiveShapeError", None)
_SHAPE_ERRORS = ((_ShapeError,) if isinstance(_ShapeError, type) else ()) + (
    ValueError, TypeError, IndexError)


@dataclass
class BatchState:
    """Feedback state: slot → (value over the batch rows, domain mask)."""

    slots: dict = field(default_factory=dict)

    def take(self, idx) -> "BatchState":
        """The state of rows ``idx`` (for a driver that runs sub-batches)."""
        return BatchState({s: (take(v, idx), np.asarray(m)[idx])
                           for s, (v, m) in self.slots.items()})


@dataclass
class _Frame:
    mask: np.ndarray
    skipped: bool


class _Return(Exception):
    pass


class Machine:
    """Executes one script, one round per ``step`` call.

    Args:
        script: a ``vm.isa.Script`` (validated).
        rng: the generator random primitives draw from.
        trace: batch rows whose execution is printed, instruction by
            instruction, with the top of the stack at those rows.
        trace_out: where the trace goes (default stderr).
    """

    def __init__(self, script: isa.Script, rng: np.random.Generator | None = None, *,
                 trace=None, trace_out=None):
        # once per script load (never per round): a script is not trusted
        # for its checksum, it is proved safe to execute
        verify(script, script.filename)
        self.script = script
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.trace = list(trace) if trace else []
        self.trace_out = trace_out
        self.state = BatchState()
        self.prims = []
        for name in script.prims:
            p = _primitives.lookup(name)
            if p is None:
                raise ProtoScriptError(f"{script.filename}: the script calls primitive "
                                       f"'{name}', which this VM does not know")
            self.prims.append(p)
        self._decode()

    # --------------------------------------------------------------- decoding
    def _decode(self) -> None:
        """Decode once: per instruction (handler, operands, pc, jump target)."""
        table = _HANDLERS
        index_of = {}
        decoded = []
        for i, (pc, op, operands) in enumerate(isa.instructions(self.script.code)):
            index_of[pc] = i
            decoded.append([table[op], operands, pc, op, None])
        index_of[len(self.script.code)] = len(decoded)
        for ins in decoded:
            op, operands, pc = ins[3], ins[1], ins[2]
            if op in isa.JUMPS:
                target = pc + isa.width(op) + operands[-1]
                if target not in index_of:
                    raise ProtoScriptError(f"{self.script.filename}: byte {pc}: {op.name} "
                                           "jumps into the middle of an instruction")
                ins[4] = index_of[target]
        self._code = [tuple(x) for x in decoded]
        self._pc_index = index_of

    def _self_edges(self, is_self) -> np.ndarray:
        """Positions of the self edges, found once per ``is_self`` array (a
        driver that keeps its hoods' edges between rounds reuses them)."""
        memo = self.__dict__.setdefault("_self_memo", {})
        hit = memo.get(id(is_self))
        if hit is not None and hit[0] is is_self:
            return hit[1]
        if len(memo) >= 64:
            memo.clear()
        idx = np.flatnonzero(is_self)
        memo[id(is_self)] = (is_self, idx)
        return idx

    def _index_after(self, pc: int) -> int:
        """Instruction index following the instruction at byte ``pc``."""
        return self._pc_index[pc] + 1

    # ------------------------------------------------------------------ round
    def step(self, inp: RoundInput) -> RoundOutput:
        """Run the script once for every device of the batch ``inp.hood``."""
        hood = inp.hood
        self.inp, self.hood, self.n = inp, hood, hood.n
        self.rows = hood.n
        self.self_idx = self._self_edges(hood.is_self)
        self.first = (np.asarray(inp.first, dtype=bool) if inp.first is not None
                      else np.zeros(hood.n, dtype=bool))
        self.mask = np.ones(hood.n, dtype=bool)
        self.frames: list = []
        self.env = [None] * max(int(self.script.header.get("env", 0)), 1)
        self.exports, self.new_state, self.actuations = {}, {}, []
        self.fn_depth = 0
        self._consts: dict = {}
        self._lifted: dict = {}
        with np.errstate(all="ignore"):
            value = self._run(0, [])
            if isinstance(value, (FieldValue, Function)):
                raise ProtoTypeError(f"the program's value is {describe(value)}; a program "
                                     "must produce a local value", self.script.span_at(0))
            actuators = self._resolve_actuators()
        self.state = BatchState(self.new_state)
        return RoundOutput(value=value, exports=self.exports, actuators=actuators)

    def _run(self, i: int, stack: list):
        code = self._code
        self.stack = stack
        try:
            while True:
                handler, operands, pc, op, target = code[i]
                if self.trace:
                    self._trace_line(pc, op, operands)
                nxt = handler(self, operands, pc, target)
                i = i + 1 if nxt is None else nxt
        except _Return:
            return self.stack.pop()

    # ------------------------------------------------------------------ trace
    def _trace_line(self, pc, op, operands) -> None:
        out = self.trace_out or sys.stderr
        line = isa.describe_instruction(self.script, pc, op, operands)
        top = ""
        if self.stack:
            top = "  top: " + ", ".join(f"[{r}] {self._show(self.stack[-1], r)}"
                                        for r in self.trace)
        print(f"{line}{top}", file=out)

    def _show(self, v, r: int) -> str:
        if isinstance(v, Function):
            return f"<fn {v.arity}>"
        if isinstance(v, FieldValue):
            lo, hi = self.hood.indptr[r], self.hood.indptr[r + 1]
            if rows(v.value) != self.hood.n_edges:
                return "<field>"
            return "field{" + ", ".join(
                f"{self.hood.dst[e]}: {self._show(v.value, e)}" for e in range(lo, hi)
                if v.valid[e]) + "}"
        if isinstance(v, tuple):
            return "(" + " ".join(self._show(x, r) for x in v) + ")"
        a = np.asarray(v)
        return f"{a[r]:.6g}" if a.ndim and r < a.shape[0] else f"{float(a):.6g}"

    # ---------------------------------------------------------------- helpers
    def _span(self, pc):
        return self.script.span_at(pc)

    def pop_n(self, n: int) -> list:
        if n == 0:
            return []
        args = self.stack[-n:]
        del self.stack[-n:]
        return args

    def adapt(self, v, pc):
        """Inside a function applied over edges, a local from outside is the
        observer's: broadcast it by ``hood.src`` (as the reference does)."""
        if not self.fn_depth or isinstance(v, Function):
            return v
        if isinstance(v, FieldValue):
            v = v.value
        r = rows(v)
        if r is None or r == self.rows:
            return v
        if r == self.n and self.rows == self.hood.n_edges:
            return take(v, self.hood.src)
        raise ProtoTypeError("a function applied by a fold uses a value from outside it "
                             "that does not match its rows", self._span(pc))

    def as_field(self, v) -> FieldValue:
        if isinstance(v, FieldValue):
            return v
        return FieldValue(self.edges_of(v), np.ones(self.hood.n_edges, dtype=bool))

    def edges_of(self, v):
        """A local value over the edges (``take`` by ``hood.src``), once per value
        and round: values are never written in place, so a value read twice
        (a variable, an argument of several fields) is lifted once."""
        hit = self._lifted.get(id(v))
        if hit is not None and hit[0] is v:
            return hit[1]
        out = take(v, self.hood.src)
        self._lifted[id(v)] = (v, out)
        return out

    def apply(self, pc, p, args, mask, prefix=()):
        try:
            return p.impl(*prefix, *args)
        except _SHAPE_ERRORS as e:
            err = e
        # A value-dependent fault may come only from rows outside the domain
        # (garbage there is never observed): retry on the domain alone.
        if mask is not None and not mask.all() and mask.any():
            idx = np.flatnonzero(mask)
            try:
                sub = p.impl(*prefix, *(take(a, idx) for a in args))
            except _SHAPE_ERRORS:
                pass
            else:
                return scatter(sub, idx, self.rows)
        if mask is not None and not mask.any():
            return zeros_like(args[0]) if args else np.zeros(self.rows)
        kinds = ", ".join(describe(a) for a in args) or "no arguments"
        raise ProtoTypeError(f"{p.name} cannot be applied to {kinds}: {err}",
                             self._span(pc)) from None

    def no_functions(self, pc, p, args) -> None:
        for a in args:
            if isinstance(a, Function):
                raise ProtoTypeError(f"{p.name} cannot take a function as an argument",
                                     self._span(pc))

    def local_only(self, v, pc, what: str) -> None:
        if isinstance(v, Function):
            raise ProtoTypeError(f"{what} cannot be a function", self._span(pc))
        if isinstance(v, FieldValue):
            raise ProtoTypeError(f"{what} cannot be {describe(v)}; summarise it with a hood "
                                 "summary first", self._span(pc))

    def no_function_context(self, pc, what: str) -> None:
        if self.fn_depth:
            raise ProtoFormError(f"{what} inside a function applied by a fold or map",
                                 self._span(pc))

    def callable(self, fn: Function, pc):
        """A function value as a vectorised Python callable (for the table's
        higher-order implementations)."""
        def call(*vals):
            if len(vals) != fn.arity:
                # the same error class as the reference's arity check
                raise ProtoArityError(f"a function of {fn.arity} argument(s) was applied to "
                                      f"{len(vals)}", self._span(pc))
            saved = (self.stack, self.rows, self.mask)
            self.rows = rows(vals) or self.rows
            self.mask = None
            self.fn_depth += 1
            try:
                out = self._run(fn.start, list(vals))
            finally:
                self.fn_depth -= 1
                self.stack, self.rows, self.mask = saved
            if isinstance(out, (FieldValue, Function)):
                raise ProtoTypeError(f"a function applied by a higher-order primitive "
                                     f"returned {describe(out)}", self._span(pc))
            return out
        return call

    def _resolve_actuators(self) -> dict:
        return resolve_actuations(self.actuations, self.n)

    def presence(self, slot) -> np.ndarray:
        """Export an empty value in ``slot``; the edges whose neighbour's
        export of it has arrived (and every self edge) are present."""
        self.exports[slot] = ((), self.mask)
        got = self.inp.received(slot)
        valid = np.zeros(self.hood.n_edges, dtype=bool)
        if got is not None and got[1] is not None:
            valid |= np.asarray(got[1], dtype=bool)
        valid[self.self_idx] = True
        return valid


# ---------------------------------------------------------------------------
# Handlers: handler(machine, operands, pc, jump_target) -> next index or None


def _halt(m: Machine, o, pc, t):
    raise _Return


def _lit(m: Machine, o, pc, t):
    key = (o[0], m.rows)
    v = m._consts.get(key)
    if v is None:
        v = m._consts[key] = constant(m.script.constants[o[0]], m.rows)
    m.stack.append(v)


def _load(m: Machine, o, pc, t):
    v = m.env[o[0]]
    if v is None:
        raise InternalError(f"VM: environment slot {o[0]} read before it was written")
    m.stack.append(m.adapt(v, pc) if m.fn_depth else v)


def _store(m: Machine, o, pc, t):
    m.env[o[0]] = m.stack.pop()


def _pop(m: Machine, o, pc, t):
    m.stack.pop()


def _prim(m: Machine, o, pc, t):
    p = m.prims[o[0]]
    args = m.pop_n(o[1])
    m.no_functions(pc, p, args)
    largs, valid = lift(args, m.hood.src, m.edges_of)
    if valid is not None and p.name == "mux" and len(args) == 3:
        valid = mux_validity(largs[0], [a.valid if isinstance(a, FieldValue) else None
                                        for a in args])
    result = m.apply(pc, p, largs, m.mask if valid is None else None)
    m.stack.append(FieldValue(result, valid) if valid is not None else result)


def _random(m: Machine, o, pc, t):
    p = m.prims[o[0]]
    args = m.pop_n(o[1])
    m.no_functions(pc, p, args)
    if not args:
        args = [np.zeros(m.rows)]  # impls size their draw by a row count
    m.stack.append(m.apply(pc, p, args, None, prefix=(m.rng,)))


def _time(m: Machine, o, pc, t):
    p = m.prims[o[0]]
    args = m.pop_n(o[1])
    if p.name == "dt":
        v = np.array(m.inp.dt, dtype=float)
        m.stack.append(m.adapt(v, pc) if m.fn_depth else v)
        return
    if p.impl is None:
        raise InternalError(f"time primitive {p.name} has no implementation")
    m.stack.append(m.apply(pc, p, [m.inp.dt, *args], m.mask))


def _sense(m: Machine, o, pc, t):
    p = m.prims[o[0]]
    args = m.pop_n(o[1])
    m.no_functions(pc, p, args)
    for a in args:
        m.local_only(a, pc, f"the argument of {p.name}")
    try:
        v = m.inp.sensors(p.name, tuple(args))
    except ChannelError as e:
        raise ProtoRuntimeError(str(e), m._span(pc)) from None
    m.stack.append(m.adapt(v, pc) if m.fn_depth else v)


def _measure(m: Machine, o, pc, t):
    p = m.prims[o[0]]
    m.no_function_context(pc, p.name)
    value = m.apply(pc, p, [m.hood], None)
    m.stack.append(FieldValue(value, m.presence(o[1])))


def _present(m: Machine, o, pc, t):
    """A local summarised over the neighbourhood is a place of the program:
    its field holds the local at every neighbour present there (whose empty
    export of this place arrived, and the self edge), as MIT Proto does."""
    value = m.stack[-1]
    if m.fn_depth or isinstance(value, (FieldValue, Function)):
        return    # left for the summary to refuse (or to take as it is)
    m.stack[-1] = FieldValue(m.edges_of(value), m.presence(o[0]))


def _summary(m: Machine, o, pc, t):
    p = m.prims[o[0]]
    m.no_function_context(pc, p.name)
    args = m.pop_n(o[1])
    m.no_functions(pc, p, args)
    f = m.as_field(args[0])
    m.stack.append(m.apply(pc, p, [f.value, m.hood, f.valid, *args[1:]], None))


def _higher(m: Machine, o, pc, t):
    p = m.prims[o[0]]
    args = m.pop_n(o[1])
    fns = [m.callable(a, pc) if isinstance(a, Function) else a for a in args]
    if "hood" in p.name:
        m.no_function_context(pc, p.name)
        f = m.as_field(fns[-1])
        call = [*fns[:-1], f.value, m.hood, f.valid]
    else:
        call = fns
    for a in call:
        if isinstance(a, FieldValue):
            raise ProtoTypeError(f"{p.name} cannot take {describe(a)} here", m._span(pc))
    m.stack.append(m.apply(pc, p, call, None))


def _act(m: Machine, o, pc, t):
    p = m.prims[o[0]]
    if m.fn_depth:
        raise ProtoFormError(f"actuator {p.name} inside a function applied by a fold or map",
                             m._span(pc))
    args = m.pop_n(o[1])
    m.no_functions(pc, p, args)
    for a in args:
        m.local_only(a, pc, f"the argument of {p.name}")
    value = args[0] if len(args) == 1 else tuple(args)
    name = p.name
    if name == "probe" and len(args) == 2:
        try:
            channel = probe_channel(args[1])
        except ChannelError as e:
            raise ProtoRuntimeError(str(e), m._span(pc)) from None
        if channel is not None:
            name, value = f"probe:{channel}", args[0]
    m.actuations.append(Actuation(name, o[2], len(m.actuations), value, m.mask, p.null))
    m.stack.append(args[0])


def _nbr(m: Machine, o, pc, t):
    if m.mask is None:
        raise ProtoFormError("nbr inside a function applied by a fold or map", m._span(pc))
    value = m.stack.pop()
    m.local_only(value, pc, "the argument of nbr")
    slot = o[0]
    m.exports[slot] = (value, m.mask)
    hood, idx = m.hood, m.self_idx
    own = take(value, hood.src[idx])
    got = m.inp.received(slot)
    # a driver whose arrays are new on every call (``received.fresh``) lets
    # the self edges be written in place instead of copying the field
    fresh = getattr(m.inp.received, "fresh", False)
    if got is None or got[0] is None:
        vals = m.edges_of(value)
        valid = np.zeros(hood.n_edges, dtype=bool)
        fresh = False
    else:
        vals, valid = got
        valid = valid if fresh else np.array(valid, dtype=bool, copy=True)
    try:
        vals = assign_in_place(vals, idx, own) if fresh else assign(vals, idx, own)
    except ValueError:
        raise ProtoTypeError("a neighbour's value of nbr has a different shape from this "
                             "device's", m._span(pc)) from None
    valid[idx] = True
    m.stack.append(FieldValue(vals, valid))


def _feedback(m: Machine, o, pc, t):
    if m.mask is None:
        raise ProtoFormError("feedback (rep/letfed/delay) inside a function applied by a "
                             "fold or map has no place to keep its state", m._span(pc))
    init = m.stack.pop()
    m.local_only(init, pc, "the initial value of a feedback")
    prev = m.state.slots.get(o[0])
    if prev is None:
        current = init
    else:
        keep = prev[1] & m.mask & ~m.first
        try:
            current = select(keep, prev[0], init, pad=True)
        except ValueError as e:
            raise ProtoTypeError(f"feedback value changed shape: {e}", m._span(pc)) from None
    m.stack.append(current)


def _setstate(m: Machine, o, pc, t):
    value = m.stack[-1]
    m.local_only(value, pc, "a feedback value")
    m.new_state[o[0]] = (value, m.mask)


def _restrict(m: Machine, o, pc, t):
    test = m.stack.pop()
    if isinstance(test, Function):
        raise ProtoTypeError("a function is not a boolean test", m._span(pc))
    if isinstance(test, FieldValue) or m.mask is None:
        # a per-edge test (inside a hood computation or a function): no set
        # of devices to restrict to; the mux that follows selects per edge
        m.frames.append(_Frame(m.mask, False))
        return None
    try:
        inner = m.mask & truth(test)
    except ValueError:
        raise ProtoTypeError(f"a restriction test must be a boolean, not {describe(test)}",
                             m._span(pc)) from None
    if o[0] and not inner.any():
        m.frames.append(_Frame(m.mask, True))
        return t                        # branch over the body
    m.frames.append(_Frame(m.mask, False))
    m.mask = inner
    return None


def _unrestrict(m: Machine, o, pc, t):
    frame = m.frames.pop()
    m.mask = frame.mask
    if frame.skipped:
        m.stack.append(constant(m.script.constants[o[0]], m.rows))


def _func(m: Machine, o, pc, t):
    here = m._index_after(pc)
    m.stack.append(Function(here, o[0]))
    return t


def _ret(m: Machine, o, pc, t):
    raise _Return


def _jump(m: Machine, o, pc, t):
    return t


_HANDLERS = {
    Op.HALT: _halt, Op.LIT: _lit, Op.LIT_W: _lit, Op.LOAD: _load, Op.LOAD_W: _load,
    Op.STORE: _store, Op.STORE_W: _store, Op.POP: _pop, Op.PRIM: _prim, Op.PRIM_W: _prim,
    Op.SENSE: _sense, Op.ACT: _act, Op.MEASURE: _measure, Op.SUMMARY: _summary,
    Op.PRESENT: _present,
    Op.HIGHER: _higher, Op.RANDOM: _random, Op.TIME: _time, Op.NBR: _nbr, Op.NBR_W: _nbr,
    Op.FEEDBACK: _feedback, Op.FEEDBACK_W: _feedback, Op.SETSTATE: _setstate,
    Op.SETSTATE_W: _setstate, Op.RESTRICT: _restrict, Op.RESTRICT_W: _restrict,
    Op.UNRESTRICT: _unrestrict, Op.UNRESTRICT_W: _unrestrict, Op.FUNC: _func,
    Op.FUNC_W: _func, Op.RET: _ret, Op.JUMP: _jump, Op.JUMP_W: _jump,
}
assert set(_HANDLERS) == set(Op), "every opcode needs a handler"

__all__ = ["Machine", "BatchState", "ProtoError"]
