"""The instruction set of the Proto VM, its script object and file format.

A script is a sequence of 1-byte opcodes, each followed by its operands
(unsigned bytes, big-endian when an operand takes two). Indices below 256
and short jumps use the 1-byte forms; the ``_W`` ("wide") forms take
2-byte operands, so a script may hold up to 65,536 constants, slots and
bytes of jump. A ``Script`` holds the code, a span for every byte, the
constant pool, the table of primitive names it calls (primitives are
called by name through the one table, so the VM and the reference share
their implementations) and a header with the static memory sections.

File format (all integers big-endian)::

    magic   b"PROTOVM\\0"          8 bytes
    version u16                    (VERSION)
    header  u16 count, then count × (u8 name length, name, u32 value)
    code    u32 length, bytes
    consts  u16 count, each a tagged constant (F float64, S symbol, T tuple)
    prims   u16 count, each u8 length + name
    files   u16 count, each u16 length + name
    spans   u32 count of runs, each (u32 bytes, u16 file, u32 line, u16 col)
    crc32   u32 of everything before it

A file that is truncated, has a bad magic, version or checksum, or whose
code does not decode is rejected with ``ProtoScriptError``; so is one whose
code the verifier (``vm.verify``) cannot prove safe to execute: a checksum
says the bytes arrived as sent, not that a compiler made them.
"""

from __future__ import annotations

import struct
import zlib
from dataclasses import dataclass, field
from enum import IntEnum

from ..language.core import Symbol
from ..language.errors import NO_SPAN, ProtoScriptError, Span

MAGIC = b"PROTOVM\0"
VERSION = 3   # 2: MEASURE carries the export slot of its presence; 3: PRESENT


class Op(IntEnum):
    """Opcodes. Operands: b = 1 byte, w = 2 bytes (see ``OPERANDS``)."""

    HALT = 0x00        # end of the round: the top of the stack is the value
    LIT = 0x01         # push constant k
    LIT_W = 0x02
    LOAD = 0x03        # push environment slot i
    LOAD_W = 0x04
    STORE = 0x05       # pop into environment slot i (a let binding)
    STORE_W = 0x06
    POP = 0x07         # discard the top of the stack
    PRIM = 0x08        # pointwise primitive p with n arguments
    PRIM_W = 0x09
    SENSE = 0x0A       # sensor p with n arguments
    ACT = 0x0B         # actuator p with n arguments, conflict depth d (w)
    MEASURE = 0x0C     # measure p; presence exported in slot e (w); pushes a field
    SUMMARY = 0x0D     # summary p of n arguments (field first)
    HIGHER = 0x0E      # higher-order primitive p with n arguments
    RANDOM = 0x0F      # random primitive p with n arguments
    TIME = 0x10        # time primitive p with n arguments (dt)
    NBR = 0x11         # pop a local value, export it in slot e, push its field
    NBR_W = 0x12
    FEEDBACK = 0x13    # pop init, push state s where kept, else init
    FEEDBACK_W = 0x14
    SETSTATE = 0x15    # write the top of the stack to state s (not popped)
    SETSTATE_W = 0x16
    RESTRICT = 0x17    # pop a domain, narrow the active mask; jump +j if empty
    RESTRICT_W = 0x18
    UNRESTRICT = 0x19  # widen the mask; a skipped body's value is constant k
    UNRESTRICT_W = 0x1A
    FUNC = 0x1B        # push a function of n parameters whose body follows (+j)
    FUNC_W = 0x1C
    RET = 0x1D         # end of a function body: the top of the stack is its value
    JUMP = 0x1E        # jump forward +j
    JUMP_W = 0x1F
    PRESENT = 0x20     # pop a local, export an empty value in slot e (w), push the
                       # local as a field over the neighbours present at this place


# Operand layout per opcode: a string of 'b' (1 byte) and 'w' (2 bytes).
OPERANDS: dict[Op, str] = {
    Op.HALT: "", Op.LIT: "b", Op.LIT_W: "w", Op.LOAD: "b", Op.LOAD_W: "w",
    Op.STORE: "b", Op.STORE_W: "w", Op.POP: "", Op.PRIM: "bb", Op.PRIM_W: "ww",
    Op.SENSE: "bb", Op.ACT: "bbw", Op.MEASURE: "bw", Op.SUMMARY: "bb",
    Op.HIGHER: "bb", Op.RANDOM: "bb", Op.TIME: "bb",
    Op.NBR: "b", Op.NBR_W: "w", Op.FEEDBACK: "b", Op.FEEDBACK_W: "w",
    Op.SETSTATE: "b", Op.SETSTATE_W: "w", Op.RESTRICT: "b", Op.RESTRICT_W: "w",
    Op.UNRESTRICT: "b", Op.UNRESTRICT_W: "w", Op.FUNC: "bb", Op.FUNC_W: "bw",
    Op.RET: "", Op.JUMP: "b", Op.JUMP_W: "w", Op.PRESENT: "w",
}

# The wide form of each narrow opcode (used when an operand exceeds 255).
WIDE = {Op.LIT: Op.LIT_W, Op.LOAD: Op.LOAD_W, Op.STORE: Op.STORE_W, Op.PRIM: Op.PRIM_W,
        Op.NBR: Op.NBR_W, Op.FEEDBACK: Op.FEEDBACK_W, Op.SETSTATE: Op.SETSTATE_W,
        Op.RESTRICT: Op.RESTRICT_W, Op.UNRESTRICT: Op.UNRESTRICT_W, Op.FUNC: Op.FUNC_W,
        Op.JUMP: Op.JUMP_W}

JUMPS = {Op.RESTRICT, Op.RESTRICT_W, Op.FUNC, Op.FUNC_W, Op.JUMP, Op.JUMP_W}
# Opcodes whose first operand indexes the primitive table.
PRIM_OPS = {Op.PRIM, Op.PRIM_W, Op.SENSE, Op.ACT, Op.MEASURE, Op.SUMMARY, Op.HIGHER,
            Op.RANDOM, Op.TIME}
CONST_OPS = {Op.LIT, Op.LIT_W, Op.UNRESTRICT, Op.UNRESTRICT_W}
NO_CONST = 0xFF      # UNRESTRICT operand: no constant (the body is never skipped)
NO_CONST_W = 0xFFFF


def width(op: Op) -> int:
    """Bytes of an instruction (opcode and operands)."""
    return 1 + sum(1 if c == "b" else 2 for c in OPERANDS[op])


def encode(op: Op, *operands: int) -> bytes:
    """One instruction as bytes; raises ``ValueError`` if an operand does not fit."""
    layout = OPERANDS[op]
    if len(operands) != len(layout):
        raise ValueError(f"{op.name} takes {len(layout)} operand(s), got {len(operands)}")
    out = bytearray([int(op)])
    for c, v in zip(layout, operands):
        limit = 0xFF if c == "b" else 0xFFFF
        if not 0 <= v <= limit:
            raise ValueError(f"{op.name} operand {v} does not fit in {c == 'b' and 1 or 2} byte(s)")
        out += bytes([v]) if c == "b" else struct.pack(">H", v)
    return bytes(out)


def fits_narrow(op: Op, *operands: int) -> bool:
    """Whether the narrow form of ``op`` can hold these operands."""
    return all(v <= 0xFF for c, v in zip(OPERANDS[op], operands) if c == "b")


def decode_at(code: bytes, pc: int) -> tuple[Op, tuple, int]:
    """(opcode, operands, next pc) of the instruction at ``pc``."""
    try:
        op = Op(code[pc])
    except ValueError:
        raise ProtoScriptError(f"bad opcode 0x{code[pc]:02x} at byte {pc}") from None
    operands, q = [], pc + 1
    for c in OPERANDS[op]:
        k = 1 if c == "b" else 2
        if q + k > len(code):
            raise ProtoScriptError(f"{op.name} at byte {pc} is cut off by the end of the code")
        operands.append(code[q] if k == 1 else struct.unpack(">H", code[q:q + 2])[0])
        q += k
    return op, tuple(operands), q


def instructions(code: bytes):
    """Every (pc, opcode, operands) of ``code`` in order."""
    pc = 0
    while pc < len(code):
        op, operands, nxt = decode_at(code, pc)
        yield pc, op, operands
        pc = nxt


# ---------------------------------------------------------------------------
# The script object


HEADER_KEYS = ("stack", "env", "state", "exports", "functions")


@dataclass
class Script:
    """A compiled program: code, constants, primitive names, spans, header.

    ``header`` holds the static sizes the machine allocates before it runs:
    ``stack`` (max depth in values), ``env`` (environment slots), ``state``
    (feedback slots), ``exports`` (export slots) and, for the memory table,
    the byte sizes of each section (``*_bytes`` keys, see
    ``compiler.memory``).
    """

    code: bytes
    constants: list = field(default_factory=list)
    prims: list = field(default_factory=list)
    spans: list = field(default_factory=list)     # one Span per byte of code
    header: dict = field(default_factory=dict)
    filename: str = "<expr>"

    def span_at(self, pc: int) -> Span:
        return self.spans[pc] if 0 <= pc < len(self.spans) else NO_SPAN

    def __eq__(self, other):
        return (isinstance(other, Script) and self.code == other.code
                and _const_eq(self.constants, other.constants)
                and self.prims == other.prims and self.header == other.header)


def _const_eq(a, b) -> bool:
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_const_eq(x, y) for x, y in zip(a, b)) and \
            type(a) is type(b)
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (a != a and b != b)
    return a == b


# ---------------------------------------------------------------------------
# Disassembler and assembler (text form, round-trips to the same bytes)


def constant_text(c) -> str:
    if isinstance(c, Symbol):
        return f"'{c.name}"
    if isinstance(c, tuple):
        return "(" + " ".join(constant_text(x) for x in c) + ")"
    return repr(float(c))


def _parse_constant(text: str):
    tokens = text.replace("(", " ( ").replace(")", " ) ").split()
    pos = 0

    def item():
        nonlocal pos
        t = tokens[pos]
        pos += 1
        if t == "(":
            out = []
            while tokens[pos] != ")":
                out.append(item())
            pos += 1
            return tuple(out)
        if t.startswith("'"):
            return Symbol(t[1:])
        return float(t)
    value = item()
    if pos != len(tokens):
        raise ValueError(f"trailing text in constant {text!r}")
    return value


def describe_instruction(script: Script, pc: int, op: Op, operands: tuple) -> str:
    """One line of disassembly: address, opcode, operands, a comment."""
    text = f"{pc:04d}  {op.name:<13}" + " ".join(str(v) for v in operands)
    note = _note(script, pc, op, operands)
    span = script.span_at(pc)
    where = f"{span.line}:{span.column}" if span.line else ""
    comment = "  ".join(x for x in (note, where) if x)
    return f"{text:<34}; {comment}" if comment else text


def _note(script, pc, op, operands) -> str:
    if op in PRIM_OPS and operands and operands[0] < len(script.prims):
        return script.prims[operands[0]]
    if op in CONST_OPS and operands and operands[0] < len(script.constants):
        return constant_text(script.constants[operands[0]])
    if op in JUMPS:
        return f"-> {pc + width(op) + operands[-1]:04d}"
    return ""


def disassemble(script: Script) -> str:
    """The script as assembler text: header, constants, primitives, code."""
    lines = [f".file {script.filename}"]
    for k, v in script.header.items():
        lines.append(f".header {k} {v}")
    for i, c in enumerate(script.constants):
        lines.append(f".const {i} {constant_text(c)}")
    for i, p in enumerate(script.prims):
        lines.append(f".prim {i} {p}")
    for pc, op, operands in instructions(script.code):
        lines.append(describe_instruction(script, pc, op, operands))
    return "\n".join(lines) + "\n"


def assemble(text: str) -> Script:
    """Assembler text (as ``disassemble`` prints it) back to a script.

    Spans are read back from the ``line:col`` comments where present.
    """
    code, spans = bytearray(), []
    consts: dict = {}
    prims: dict = {}
    header: dict = {}
    filename = "<asm>"
    for lineno, raw in enumerate(text.splitlines(), 1):
        body, _, comment = raw.partition(";")
        body = body.strip()
        if not body:
            continue
        try:
            if body.startswith(".file"):
                filename = body[5:].strip() or filename
            elif body.startswith(".header"):
                _, k, v = body.split(None, 2)
                header[k] = int(v)
            elif body.startswith(".const"):
                _, i, v = body.split(None, 2)
                consts[int(i)] = _parse_constant(v)
            elif body.startswith(".prim"):
                _, i, v = body.split(None, 2)
                prims[int(i)] = v.strip()
            else:
                parts = body.split()
                if parts[0].isdigit():
                    parts = parts[1:]
                op = Op[parts[0]]
                ins = encode(op, *(int(x) for x in parts[1:]))
                code += ins
                spans.extend([_span_from_comment(comment, filename)] * len(ins))
        except (ValueError, KeyError, IndexError) as e:
            raise ProtoScriptError(f"assembler line {lineno}: cannot read {raw.strip()!r} "
                                   f"({e})") from None
    return Script(bytes(code), [consts[i] for i in sorted(consts)],
                  [prims[i] for i in sorted(prims)], spans, header, filename)


def _span_from_comment(comment: str, filename: str) -> Span:
    for tok in comment.split():
        a, sep, b = tok.partition(":")
        if sep and a.isdigit() and b.isdigit():
            return Span(filename, int(a), int(b))
    return NO_SPAN


# ---------------------------------------------------------------------------
# Binary file format


def _const_bytes(c) -> bytes:
    if isinstance(c, Symbol):
        name = c.name.encode("utf-8")
        return b"S" + struct.pack(">H", len(name)) + name
    if isinstance(c, tuple):
        return b"T" + struct.pack(">H", len(c)) + b"".join(_const_bytes(x) for x in c)
    return b"F" + struct.pack(">d", float(c))


def to_bytes(script: Script) -> bytes:
    out = bytearray(MAGIC)
    out += struct.pack(">H", VERSION)
    out += struct.pack(">H", len(script.header))
    for k, v in script.header.items():
        kb = k.encode("utf-8")
        out += bytes([len(kb)]) + kb + struct.pack(">I", int(v))
    out += struct.pack(">I", len(script.code)) + script.code
    out += struct.pack(">H", len(script.constants))
    for c in script.constants:
        out += _const_bytes(c)
    out += struct.pack(">H", len(script.prims))
    for p in script.prims:
        pb = p.encode("utf-8")
        out += bytes([len(pb)]) + pb
    # the script's own file first, then every file its spans name
    files = [script.filename] + sorted({s.file for s in script.spans} - {script.filename})
    out += struct.pack(">H", len(files))
    for f in files:
        fb = f.encode("utf-8")
        out += struct.pack(">H", len(fb)) + fb
    runs = _span_runs(script.spans)
    out += struct.pack(">I", len(runs))
    for count, s in runs:
        out += struct.pack(">IHIH", count, files.index(s.file), s.line, s.column)
    out += struct.pack(">I", zlib.crc32(bytes(out)))
    return bytes(out)


def _span_runs(spans) -> list:
    runs = []
    for s in spans:
        s = Span(s.file, s.line, s.column)
        if runs and runs[-1][1] == s:
            runs[-1][0] += 1
        else:
            runs.append([1, s])
    return runs


class _Reader:
    def __init__(self, data: bytes):
        self.data, self.pos = data, 0

    def take(self, n: int) -> bytes:
        if self.pos + n > len(self.data):
            raise ProtoScriptError(f"script file is truncated (wanted {n} byte(s) at offset "
                                   f"{self.pos}, file has {len(self.data)})")
        b = self.data[self.pos:self.pos + n]
        self.pos += n
        return b

    def unpack(self, fmt: str):
        return struct.unpack(fmt, self.take(struct.calcsize(fmt)))

    def const(self, depth: int = 0):
        if depth > 64:
            raise ProtoScriptError("script constant nested too deeply")
        tag = self.take(1)
        if tag == b"F":
            return self.unpack(">d")[0]
        if tag == b"S":
            (n,) = self.unpack(">H")
            return Symbol(self._text(n))
        if tag == b"T":
            (n,) = self.unpack(">H")
            return tuple(self.const(depth + 1) for _ in range(n))
        raise ProtoScriptError(f"bad constant tag {tag!r} at offset {self.pos - 1}")

    def _text(self, n: int) -> str:
        try:
            return self.take(n).decode("utf-8")
        except UnicodeDecodeError:
            raise ProtoScriptError(f"bad text in script file near offset {self.pos}") from None


def from_bytes(data: bytes, filename: str = "<script>") -> Script:
    """Read a script file; ``ProtoScriptError`` if it is corrupt or truncated."""
    if len(data) < len(MAGIC) + 6:
        raise ProtoScriptError(f"{filename}: not a Proto script (file is {len(data)} bytes)")
    if data[:len(MAGIC)] != MAGIC:
        raise ProtoScriptError(f"{filename}: not a Proto script (bad magic number)")
    body, (crc,) = data[:-4], struct.unpack(">I", data[-4:])
    r = _Reader(body)
    r.take(len(MAGIC))
    (version,) = r.unpack(">H")
    if version != VERSION:
        raise ProtoScriptError(f"{filename}: script version {version}, this VM reads {VERSION}",
                               hint="compile the program again with `proto-ref compile`")
    if zlib.crc32(body) != crc:
        # distinguish a cut-off file from a damaged one for the message
        _check_truncation(r, filename)
        raise ProtoScriptError(f"{filename}: script file is corrupt (checksum mismatch)")
    return _read_body(r, filename, len(body))


def _check_truncation(r: _Reader, filename: str) -> None:
    try:
        _read_body(r, filename, len(r.data), strict=False)
    except ProtoScriptError as e:
        if "truncated" in e.message:
            raise ProtoScriptError(f"{filename}: {e.message}") from None


def _read_body(r: _Reader, filename: str, end: int, strict: bool = True) -> Script:
    (nh,) = r.unpack(">H")
    header = {}
    for _ in range(nh):
        (k,) = r.unpack(">B")
        key = r._text(k)
        header[key] = r.unpack(">I")[0]
    (ncode,) = r.unpack(">I")
    code = r.take(ncode)
    (nc,) = r.unpack(">H")
    consts = [r.const() for _ in range(nc)]
    (npr,) = r.unpack(">H")
    prims = []
    for _ in range(npr):
        (k,) = r.unpack(">B")
        prims.append(r._text(k))
    (nf,) = r.unpack(">H")
    files = []
    for _ in range(nf):
        (k,) = r.unpack(">H")
        files.append(r._text(k))
    (nruns,) = r.unpack(">I")
    spans = []
    for _ in range(nruns):
        count, fi, line, col = r.unpack(">IHIH")
        if fi >= len(files) or len(spans) + count > len(code):
            raise ProtoScriptError(f"{filename}: bad span table")
        spans.extend([Span(files[fi], line, col)] * count)
    if strict and r.pos != end:
        raise ProtoScriptError(f"{filename}: {end - r.pos} unexpected byte(s) after the spans")
    if len(spans) != len(code):
        raise ProtoScriptError(f"{filename}: span table covers {len(spans)} of "
                               f"{len(code)} code bytes")
    script = Script(code, consts, prims, spans, header, filename=files[0] if files else filename)
    from .verify import verify   # (verify builds on this module)

    verify(script, filename)
    return script


def validate(script: Script, filename: str = "<script>") -> None:
    """Check that the code decodes and every index it holds is in range."""
    n_const, n_prim = len(script.constants), len(script.prims)
    last = None
    for pc, op, operands in instructions(script.code):
        last = op
        if op in PRIM_OPS and operands[0] >= n_prim:
            raise ProtoScriptError(f"{filename}: byte {pc}: {op.name} names primitive "
                                   f"{operands[0]}, the script has {n_prim}")
        if op in CONST_OPS and operands[0] >= n_const and operands[0] not in (NO_CONST,
                                                                               NO_CONST_W):
            raise ProtoScriptError(f"{filename}: byte {pc}: {op.name} names constant "
                                   f"{operands[0]}, the script has {n_const}")
        if op in JUMPS and pc + width(op) + operands[-1] > len(script.code):
            raise ProtoScriptError(f"{filename}: byte {pc}: {op.name} jumps past the end")
    if script.code and last is not Op.HALT:
        raise ProtoScriptError(f"{filename}: the code does not end with HALT")
    for key in ("stack", "env", "state", "exports"):
        if key not in script.header:
            raise ProtoScriptError(f"{filename}: header lacks '{key}'")
