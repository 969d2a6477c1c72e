"""The script verifier: what the VM checks before it trusts a script.

A script is exactly what travels between devices (viral distribution), so
the machine must not rely on a correct checksum: a checksum says the bytes
arrived as sent, not that a compiler made them. As WebAssembly validation
or the JVM's verifier do, ``verify`` proves in one linear pass over the
code, before the first round, that no instruction can take the machine
outside its model:

* every instruction decodes, every opcode is known, and its primitive
  index names a primitive of the script's table whose *kind* the opcode
  executes (PRIM a pointwise one, SUMMARY a summary, ...) with an arity the
  primitive accepts;
* constant indices are in the pool; environment, state and export slot
  indices are below the header's sizes, and the header's sizes are within
  what the instruction set can address (and, given a platform, what its
  memory could ever hold);
* the code is structured as the compiler emits it: RESTRICT ... UNRESTRICT
  pairs nest, a skipping RESTRICT jumps exactly to its UNRESTRICT and that
  names the constant a skipped body leaves; a FUNC body ends with its RET
  at the jump target; the main code ends with the one HALT; JUMP (which
  the compiler never emits) is refused;
* the stack depth is known at every instruction: nothing pops below its
  region's floor (a restricted body cannot consume values from outside
  it), a body leaves exactly one value, and the depth never exceeds the
  header's ``stack``; a function value (FUNC) is consumed only by a
  higher-order primitive at a ``fn`` parameter and never stored;
* an environment slot is read only where a STORE has certainly written it
  (a store in a body that may be skipped, or in a function that may never
  be called, does not count after it).

A rejected script raises ``ProtoScriptError`` naming the file and the byte
offset of the offending instruction. The pass is linear in the code size
(iterative, so no nesting depth can exhaust the Python stack) and runs once
per script load, never per round.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..language import primitives as _primitives
from ..language.errors import ProtoScriptError
from . import isa
from .isa import Op

# Slot counts the wide operands can address: a header claiming more is lying
# (and would make the machine allocate for nothing).
MAX_SLOTS = 1 << 16

# Which primitive kind each primitive-calling opcode executes.
OP_KINDS = {Op.PRIM: "pointwise", Op.PRIM_W: "pointwise", Op.SENSE: "sensor",
            Op.ACT: "actuator", Op.MEASURE: "measure", Op.SUMMARY: "summary",
            Op.HIGHER: "higher", Op.RANDOM: "random", Op.TIME: "time"}

_VAL, _FN = "v", "f"

_LOADS = {Op.LOAD, Op.LOAD_W}
_STORES = {Op.STORE, Op.STORE_W}
_NBRS = {Op.NBR, Op.NBR_W}
_FEEDBACKS = {Op.FEEDBACK, Op.FEEDBACK_W}
_SETSTATES = {Op.SETSTATE, Op.SETSTATE_W}
_RESTRICTS = {Op.RESTRICT, Op.RESTRICT_W}
_UNRESTRICTS = {Op.UNRESTRICT, Op.UNRESTRICT_W}
_FUNCS = {Op.FUNC, Op.FUNC_W}
_LITS = {Op.LIT, Op.LIT_W}


@dataclass
class _Region:
    """An open piece of structure: a restricted body or a function body."""

    kind: str                 # "restrict" | "func"
    pc: int                   # where it opened
    floor: int                # stack depth below which the body may not pop
    end: int | None           # byte offset of its closing instruction (if known)
    skippable: bool = False   # a restricted body the machine may jump over
    undo: int = 0             # length of the store log when it opened
    outer: list = field(default_factory=list)   # the enclosing stack (func)


class _Verifier:
    def __init__(self, script: isa.Script, filename: str):
        self.s, self.filename = script, filename
        self.code = script.code
        self.n_const, self.n_prim = len(script.constants), len(script.prims)
        h = script.header
        self.env, self.state, self.exports = (int(h.get(k, 0)) for k in
                                              ("env", "state", "exports"))
        self.stack_limit = int(h.get("stack", 0))
        self.prims = [_primitives.lookup(name) for name in script.prims]

    def fail(self, pc: int, msg: str):
        raise ProtoScriptError(f"{self.filename}: byte {pc}: {msg}")

    # ------------------------------------------------------------------ run
    def run(self) -> None:
        self.header()
        if not self.code:
            raise ProtoScriptError(f"{self.filename}: the script has no code")
        stack: list = []            # kinds of the values on the current stack
        regions: list = []          # open regions, innermost last
        assigned: set = set()       # environment slots certainly written
        log: list = []              # slots first written, in order (for undo)
        self.peak = 0
        pc, end = 0, len(self.code)
        halted = False
        while pc < end:
            try:
                op, o, nxt = isa.decode_at(self.code, pc)
            except ProtoScriptError as e:
                raise ProtoScriptError(f"{self.filename}: {e.message}") from None
            if halted:
                self.fail(pc, f"{op.name} after the final HALT")
            floor = regions[-1].floor if regions else 0
            if regions and self.past_end(regions[-1], pc):
                r = regions[-1]
                if r.kind == "restrict":
                    self.fail(r.pc, f"RESTRICT jumps to byte {r.end}, which is not its "
                                    "UNRESTRICT")
                self.fail(pc, f"the function body opened at byte {regions[-1].pc} "
                              f"runs past its end (byte {regions[-1].end})")
            if op in isa.PRIM_OPS:
                self.prim(pc, op, o, stack, floor)
            elif op in _LITS:
                self.const(pc, op, o[0])
                stack.append(_VAL)
            elif op in _LOADS:
                self.slot(pc, op, o[0], self.env, "environment")
                if o[0] not in assigned:
                    self.fail(pc, f"{op.name} reads environment slot {o[0]} before any "
                                  "STORE certainly wrote it")
                stack.append(_VAL)
            elif op in _STORES:
                self.slot(pc, op, o[0], self.env, "environment")
                self.pop(pc, op, stack, floor, 1, "a value")
                if o[0] not in assigned:
                    assigned.add(o[0])
                    log.append(o[0])
            elif op is Op.POP:
                self.pop(pc, op, stack, floor, 1, None)
            elif op in _NBRS or op is Op.PRESENT:
                self.slot(pc, op, o[0], self.exports, "export")
                self.pop(pc, op, stack, floor, 1, "a value")
                stack.append(_VAL)
            elif op in _FEEDBACKS:
                self.slot(pc, op, o[0], self.state, "state")
                self.pop(pc, op, stack, floor, 1, "a value")
                stack.append(_VAL)
            elif op in _SETSTATES:
                self.slot(pc, op, o[0], self.state, "state")
                self.need(pc, op, stack, floor, 1)
                if stack[-1] != _VAL:
                    self.fail(pc, f"{op.name} would keep a function as state")
            elif op in _RESTRICTS:
                self.pop(pc, op, stack, floor, 1, "a value")
                target = nxt + o[0]
                if o[0] and target >= end:
                    self.fail(pc, f"{op.name} jumps past the end of the code")
                regions.append(_Region("restrict", pc, len(stack), target if o[0] else None,
                                       skippable=bool(o[0]), undo=len(log)))
            elif op in _UNRESTRICTS:
                self.unrestrict(pc, op, o, stack, regions, assigned, log)
            elif op in _FUNCS:
                target = nxt + o[1]
                if o[1] == 0 or target > end:
                    self.fail(pc, f"{op.name} body of {o[1]} byte(s) does not fit the code")
                regions.append(_Region("func", pc, 0, target, undo=len(log), outer=stack))
                stack = [_VAL] * o[0]
            elif op is Op.RET:
                stack = self.ret(pc, op, nxt, stack, regions, assigned, log)
            elif op is Op.HALT:
                if regions:
                    self.fail(pc, f"HALT inside the {regions[-1].kind} body opened at byte "
                                  f"{regions[-1].pc}")
                self.result(pc, op, stack, 0)
                halted = True
            else:                                   # JUMP, JUMP_W
                self.fail(pc, f"{op.name} is not part of the verified instruction set "
                              "(the compiler never emits it)")
            self.peak = max(self.peak, len(stack))
            if self.peak > self.stack_limit:
                self.fail(pc, f"the stack reaches depth {self.peak}, the header allows "
                              f"{self.stack_limit}")
            pc = nxt
        if not halted:
            raise ProtoScriptError(f"{self.filename}: the code does not end with HALT")

    @staticmethod
    def past_end(r: _Region, pc: int) -> bool:
        if r.end is None:
            return False
        # a restricted body closes AT its end (the UNRESTRICT), a function
        # body's RET ends just before it
        return pc > r.end if r.kind == "restrict" else pc >= r.end

    # --------------------------------------------------------------- header
    def header(self) -> None:
        h = self.s.header
        for key in ("stack", "env", "state", "exports"):
            if key not in h:
                raise ProtoScriptError(f"{self.filename}: header lacks '{key}'")
        for key, v in h.items():
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise ProtoScriptError(f"{self.filename}: header '{key}' is {v!r}, not a "
                                       "count")
        for key in ("env", "state", "exports", "stack"):
            if h[key] > MAX_SLOTS:
                raise ProtoScriptError(f"{self.filename}: header '{key}' is {h[key]}; a "
                                       f"script can address at most {MAX_SLOTS}")

    # -------------------------------------------------------------- helpers
    def need(self, pc, op, stack, floor, n) -> None:
        if len(stack) - n < floor:
            where = "" if floor == 0 else " of its body"
            self.fail(pc, f"{op.name} needs {n} value(s) on the stack{where}, "
                          f"{len(stack) - floor} there")

    def pop(self, pc, op, stack, floor, n, what) -> list:
        self.need(pc, op, stack, floor, n)
        got = stack[len(stack) - n:]
        del stack[len(stack) - n:]
        if what is not None and _FN in got:
            self.fail(pc, f"{op.name} takes {what}, not a function")
        return got

    def const(self, pc, op, k) -> None:
        if k >= self.n_const:
            self.fail(pc, f"{op.name} names constant {k}, the script has {self.n_const}")

    def slot(self, pc, op, k, size, what) -> None:
        if k >= size:
            self.fail(pc, f"{op.name} names {what} slot {k}, the header has {size}")

    def prim(self, pc, op, o, stack, floor) -> None:
        k = o[0]
        if k >= self.n_prim:
            self.fail(pc, f"{op.name} names primitive {k}, the script has {self.n_prim}")
        p = self.prims[k]
        name = self.s.prims[k]
        if p is None:
            self.fail(pc, f"{op.name} calls primitive '{name}', which this VM does not know")
        want = OP_KINDS[op]
        if p.kind != want:
            self.fail(pc, f"{op.name} executes {want} primitives; '{name}' is {p.kind}")
        argc = 0 if op is Op.MEASURE else o[1]
        if not p.accepts(argc):
            self.fail(pc, f"{op.name} calls '{name}' with {argc} argument(s); it takes "
                          f"{p.arity_text()}")
        if op is Op.SUMMARY and argc < 1:
            self.fail(pc, f"SUMMARY '{name}' needs its field argument")
        self.need(pc, op, stack, floor, argc)
        args = stack[len(stack) - argc:]
        del stack[len(stack) - argc:]
        fn_at = self.fn_params(p, argc) if op is Op.HIGHER else set()
        for i, kind in enumerate(args):
            if (kind == _FN) != (i in fn_at):
                what = "a function" if i in fn_at else "a value"
                self.fail(pc, f"argument {i + 1} of '{name}' must be {what}")
        stack.append(_VAL)

    @staticmethod
    def fn_params(p, argc) -> set:
        sig = _primitives.parse_signature(p.signature)
        out = set()
        for i in range(argc):
            pat = sig.params[i] if i < len(sig.params) else (
                sig.params[-1] if sig.variadic and sig.params else "any")
            if pat == "fn":
                out.add(i)
        return out

    def result(self, pc, op, stack, floor) -> None:
        if len(stack) - floor != 1:
            self.fail(pc, f"{op.name} with {len(stack) - floor} value(s) on the stack; the "
                          "code must leave exactly one")
        if stack[-1] != _VAL:
            self.fail(pc, f"{op.name}: the value left is a function")

    def unrestrict(self, pc, op, o, stack, regions, assigned, log) -> None:
        if not regions or regions[-1].kind != "restrict":
            self.fail(pc, f"{op.name} without an open RESTRICT")
        r = regions.pop()
        self.result(pc, op, stack, r.floor)
        if r.skippable:
            if r.end != pc:
                self.fail(r.pc, f"RESTRICT jumps to byte {r.end}, its UNRESTRICT is at {pc}")
            # the machine pushes this constant for a skipped body (an operand
            # it never reads otherwise, where NO_CONST may stand in it)
            if o[0] >= self.n_const:
                self.fail(pc, f"{op.name} of a body that may be skipped names constant "
                              f"{o[0]}, the script has {self.n_const}")
            # a skipped body's stores never happened
            self.undo(assigned, log, r.undo)

    def ret(self, pc, op, nxt, stack, regions, assigned, log) -> list:
        if not regions or regions[-1].kind != "func":
            self.fail(pc, "RET outside a function body")
        r = regions.pop()
        if nxt != r.end:
            self.fail(pc, f"RET before the end of the function body opened at byte {r.pc} "
                          f"(it ends at byte {r.end})")
        self.result(pc, op, stack, 0)
        # the function may never be called: its stores do not count outside
        self.undo(assigned, log, r.undo)
        outer = r.outer
        outer.append(_FN)
        return outer

    @staticmethod
    def undo(assigned, log, mark) -> None:
        while len(log) > mark:
            assigned.discard(log.pop())


def verify(script: isa.Script, filename: str | None = None, *, platform=None) -> None:
    """Prove ``script`` safe to execute, or raise ``ProtoScriptError``.

    Args:
        script: the decoded script.
        filename: named in errors (default: the script's own).
        platform: a platform name: also refuse a header whose slots could
            never fit that platform's RAM (each slot holds at least a scalar).
    """
    name = filename or script.filename
    _Verifier(script, name).run()
    if platform is not None:
        _fits(script, name, platform)


def header_fits(script: isa.Script, platform) -> None:
    """Refuse a script whose header could never fit ``platform``'s RAM (a
    platform name or object; one without resource figures is not checked)."""
    from ..platforms.resources import names

    name = getattr(platform, "name", platform)
    if isinstance(name, str) and name in names():
        _fits(script, script.filename, name)


def _fits(script: isa.Script, filename: str, platform: str) -> None:
    from ..platforms.resources import resources

    r = resources(platform)
    budget = r["ram_bytes"] - r["kernel_bytes"]
    if budget == math.inf:
        return
    h = script.header
    slots = sum(int(h.get(k, 0)) for k in ("stack", "env", "state", "exports"))
    least = slots * (r["tag_bytes"] + r["scalar_bytes"])
    if least > budget:
        raise ProtoScriptError(f"{filename}: the header's {slots} stack, environment, state "
                               f"and export slots need at least {least} bytes; {platform} "
                               f"gives the VM {int(budget)}")


__all__ = ["verify", "header_fits", "MAX_SLOTS"]
