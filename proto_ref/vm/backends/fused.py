"""The fused backend: a script translated once into one Python function per round.

The interpreting ``Machine`` pays, on every instruction of every round, a
Python dispatch, a stack push and pop, the lifting and validity bookkeeping
of ``vm.values`` and a fresh allocation for every edge-sized temporary.
``FusedMachine`` translates the script once (per script load) into
straight-line Python over whole-batch arrays, in which

* the stack is gone: every stack value is a Python local, its kind (local
  value or neighbourhood field) known at translation time;
* a local is lifted to the edges once per round however many fields use it
  (``dt``, a ``let`` variable), constants are built once per round;
* a field whose neighbours are all present carries no validity array
  (``None``), so the ANDs of validities and the masking ``where`` of the
  summaries are skipped: a ``+`` summary then only overwrites the self
  edges with the identity;
* edge-sized temporaries of arithmetic and comparisons are written into
  buffers kept between rounds (``out=``; a field never outlives its round:
  exports, state and the value are locals), which spares the allocator a
  fresh mapping (and its page faults) per operation;
* a comparison consumed only by a min/max/any/all summary stays boolean and
  is reduced with ``logical_or.reduceat`` instead of being converted to
  floats and reduced with a float ``maximum.reduceat``;
* a local that every device holds with the same bits (``dt`` on a
  synchronous platform) enters an edge arithmetic or comparison as one
  float: a broadcast, not a gather;
* an edge arithmetic whose operands cannot change between rounds (arrays
  nobody may write, such as the kernel's shared lags, and uniform floats)
  keeps its result; an n-ary fold's first step serves a later binary
  operation of the same operands in the round;
* a second ``nbr`` of one value under one restriction takes the first's
  field when the driver vouches the two slots arrived identical
  (``received.same``); an ``nbr`` or a presence place is read from the
  driver's blackboard where it lends it (``received.rows``), gathered into
  the machine's own buffer;
* literals are built once per machine and size, read-only.

Every fast path computes the same float operations in the same order as
the table's implementation it replaces (checked at run time: a value that
is not a plain float64 column, a tuple for instance, takes the table's
implementation), so results are bit-identical to the interpreter's.

Restriction becomes Python ``if`` blocks: the active mask is narrowed for
the body (exports, state and actuations of the body carry it) and a body no
device of the batch entered is skipped, its value the compiler's constant,
exactly as the interpreter's RESTRICT/UNRESTRICT do.

Scripts with instructions the translation does not cover (functions and
higher-order primitives) run on the
interpreter, as does a traced run. Any exception inside a fused round
re-runs that batch on the interpreter, which raises the located error the
interpreter raises (same class, same span) or, should the fused code have
failed where the interpreter does not, gives the interpreter's result;
``fallbacks`` counts such rounds.
"""


from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ...runtime import RoundOutput, resolve_actuations
from ...runtime import nonzero_count, quiet_off, quiet_on
from ..isa import Op
from ..machine import BatchState, Machine
from . import fused_rt as rt

# Opcodes the translation covers; any other makes the script run on the
# interpreter (functions, higher-order primitives).
_COVERED = {Op.HALT, Op.LIT, Op.LIT_W, Op.LOAD, Op.LOAD_W, Op.STORE, Op.STORE_W, Op.POP,
            Op.PRIM, Op.PRIM_W, Op.SENSE, Op.ACT, Op.MEASURE, Op.SUMMARY, Op.TIME,
            Op.NBR, Op.NBR_W, Op.FEEDBACK, Op.FEEDBACK_W, Op.SETSTATE, Op.SETSTATE_W,
            Op.RANDOM, Op.PRESENT, Op.RESTRICT, Op.RESTRICT_W, Op.UNRESTRICT,
            Op.UNRESTRICT_W}

_LOCAL, _FIELD = "L", "F"

# a fold's mark, replaced once the emitter knows whether its last step may wait
_DEFER = re.compile(r"<<defer (\w+)>>")


class Uncovered(Exception):
    """The script uses something the fused translation does not cover."""


@dataclass(eq=False)
class _Val:
    name: str
    kind: str                 # _LOCAL or _FIELD
    uses: int = 0
    buffered: bool = False    # values live in one of the machine's edge buffers
    cmp: tuple = None         # (ufunc name, a, b) for a comparison kept boolean
    lifted: str = None        # name of this local lifted to the edges
    ulifted: str = None       # ... or, where the consumer takes one, a scalar if uniform
    node: object = None       # the node that made it


@dataclass(eq=False)
class _Node:
    op: str
    pc: int
    args: list
    out: _Val = None
    info: dict = field(default_factory=dict)


# ---------------------------------------------------------------- translation

class _Builder:
    """Script → list of nodes over named values (the stack resolved)."""

    def __init__(self, script, prims):
        self.script, self.prims = script, prims
        self.nodes: list = []
        self.count = 0
        self.consts: dict = {}
        self.dt: _Val | None = None
        self.random = False      # the script draws from the machine's generator
        self.frames: list = []   # open restrictions: (node or None, saved scope)
        self.nbrs: dict = {}     # (value, open restrictions) -> its first nbr node

    def new(self, kind, prefix="v") -> _Val:
        self.count += 1
        return _Val(f"{prefix}{self.count}", kind)

    def build(self) -> list:
        from ..isa import instructions

        stack: list = []
        env: dict = {}
        for pc, op, o in instructions(self.script.code):
            if op not in _COVERED:
                raise Uncovered(op.name)
            getattr(self, "op_" + op.name.removesuffix("_W").lower())(pc, o, stack, env)
            if op is Op.HALT:
                break
        return self.nodes

    def emit(self, op, pc, args, kind=None, **info) -> _Val:
        out = self.new(kind) if kind else None
        for a in args:
            a.uses += 1
        self.nodes.append(_Node(op, pc, list(args), out, info))
        if out is not None:
            out.node = self.nodes[-1]
        return out

    @staticmethod
    def pop(stack, n):
        if n == 0:
            return []
        args = stack[-n:]
        del stack[-n:]
        return args

    # -- one method per opcode
    def op_halt(self, pc, o, stack, env):
        v = stack[-1]
        if v.kind != _LOCAL:
            raise Uncovered("a field as the program's value")
        self.emit("halt", pc, [v])

    def op_lit(self, pc, o, stack, env):
        v = self.consts.get(o[0])
        if v is None:
            v = self.consts[o[0]] = self.emit("lit", pc, [], _LOCAL, k=o[0])
        stack.append(v)

    def op_load(self, pc, o, stack, env):
        if o[0] not in env:
            raise Uncovered("environment slot read before written")
        stack.append(env[o[0]])

    def op_store(self, pc, o, stack, env):
        env[o[0]] = stack.pop()

    def op_pop(self, pc, o, stack, env):
        stack.pop()

    def op_prim(self, pc, o, stack, env):
        p = self.prims[o[0]]
        args = self.pop(stack, o[1])
        kind = _FIELD if any(a.kind == _FIELD for a in args) else _LOCAL
        stack.append(self.emit("prim", pc, args, kind, p=p))

    def op_sense(self, pc, o, stack, env):
        p = self.prims[o[0]]
        args = self.pop(stack, o[1])
        if any(a.kind != _LOCAL for a in args):
            raise Uncovered("a field as a sensor argument")
        stack.append(self.emit("sense", pc, args, _LOCAL, p=p))

    def op_act(self, pc, o, stack, env):
        p = self.prims[o[0]]
        args = self.pop(stack, o[1])
        if any(a.kind != _LOCAL for a in args):
            raise Uncovered("a field as an actuator argument")
        self.emit("act", pc, args, None, p=p, depth=o[2])
        stack.append(args[0])

    def op_measure(self, pc, o, stack, env):
        stack.append(self.emit("measure", pc, [], _FIELD, p=self.prims[o[0]], slot=o[1]))

    def op_summary(self, pc, o, stack, env):
        p = self.prims[o[0]]
        args = self.pop(stack, o[1])
        if any(a.kind != _LOCAL for a in args[1:]):
            raise Uncovered("a field as a summary's extra argument")
        stack.append(self.emit("summary", pc, args, _LOCAL, p=p))

    def op_time(self, pc, o, stack, env):
        p = self.prims[o[0]]
        args = self.pop(stack, o[1])
        if p.name == "dt":
            if self.dt is None:
                self.dt = self.emit("dt", pc, [], _LOCAL)
            stack.append(self.dt)
            return
        if p.impl is None or any(a.kind != _LOCAL for a in args):
            raise Uncovered(f"time primitive {p.name}")
        stack.append(self.emit("time", pc, args, _LOCAL, p=p))

    def op_random(self, pc, o, stack, env):
        p = self.prims[o[0]]
        args = self.pop(stack, o[1])
        if any(a.kind != _LOCAL for a in args):
            raise Uncovered("a field as a random primitive's argument")
        self.random = True
        stack.append(self.emit("random", pc, args, _LOCAL, p=p))

    def op_restrict(self, pc, o, stack, env):
        test = stack.pop()
        if test.kind != _LOCAL:
            # a per-edge test: no set of devices to restrict to (the mux that
            # follows selects per edge), as the interpreter's frame without mask
            self.frames.append((None, None))
            return
        node = _Node("restrict", pc, [test], None, {"skip": o[0] != 0, "id": len(self.frames)})
        test.uses += 1
        self.nodes.append(node)
        # values first built inside the body (a constant, dt) are not
        # defined after it: its scope ends at UNRESTRICT
        self.frames.append((node, (dict(self.consts), self.dt, dict(env))))

    def op_unrestrict(self, pc, o, stack, env):
        node, scope = self.frames.pop()
        if node is None:
            return
        body = stack.pop()
        if node.info["skip"] and body.kind != _LOCAL:
            raise Uncovered("a restricted field that may be skipped")
        self.consts, self.dt = scope[0], scope[1]
        env.clear()
        env.update(scope[2])
        out = self.emit("unrestrict", pc, [body], body.kind, k=o[0], opened=node)
        stack.append(out)

    def op_present(self, pc, o, stack, env):
        v = stack[-1]
        if v.kind == _LOCAL:      # (a field is left as it is, as the interpreter does)
            stack[-1] = self.emit("present", pc, [v], _FIELD, slot=o[0])

    def op_nbr(self, pc, o, stack, env):
        v = stack.pop()
        if v.kind != _LOCAL:
            raise Uncovered("nbr of a field")
        # an earlier nbr of the same value under the same restriction exports
        # the same thing with the same mask on every device: what arrives in
        # the two slots is the same unless the driver says otherwise
        scope = (id(v),) + tuple(id(n) for n, _ in self.frames if n is not None)
        earlier = self.nbrs.get(scope)
        out = self.emit("nbr", pc, [v], _FIELD, slot=o[0], again=earlier)
        self.nbrs.setdefault(scope, self.nodes[-1])
        stack.append(out)

    def op_feedback(self, pc, o, stack, env):
        v = stack.pop()
        if v.kind != _LOCAL:
            raise Uncovered("a field as a feedback's initial value")
        stack.append(self.emit("feedback", pc, [v], _LOCAL, slot=o[0]))

    def op_setstate(self, pc, o, stack, env):
        v = stack[-1]
        if v.kind != _LOCAL:
            raise Uncovered("a field as a feedback value")
        self.emit("setstate", pc, [v], None, slot=o[0])


_ARITH = {"+": "add", "-": "subtract", "*": "multiply", "/": "true_divide",
          "max": "maximum", "min": "minimum"}
_BOOL = np.dtype(np.bool_)
_NTH = {"1st": 0, "2nd": 1, "3rd": 2}
_CMP = {"<": "less", "<=": "less_equal", ">": "greater", ">=": "greater_equal",
        "=": "equal"}
# summaries the boolean path reduces: name -> (reduction, plus)
_BOOL_SUMMARIES = {"max-hood": ("max", False), "max-hood+": ("max", True),
                   "min-hood": ("min", False), "min-hood+": ("min", True),
                   "any-hood": ("any", False), "any-hood+": ("any", True),
                   "all-hood": ("all", False), "all-hood+": ("all", True)}
# summaries of a comparison a field's least value a row decides (rt.summary_row)
_ROW_SUMMARIES = ("max-hood", "max-hood+", "any-hood", "any-hood+")
# summaries of scalar fields the fast path reduces: name -> (ufunc, identity, plus)
_SUMMARIES = {"max-hood": ("maximum", "-inf", False), "max-hood+": ("maximum", "-inf", True),
              "min-hood": ("minimum", "inf", False), "min-hood+": ("minimum", "inf", True),
              "sum-hood": ("add", "0.0", False)}


class _Emitter:
    """Nodes → the source of ``_round(M, inp)``."""

    def __init__(self, nodes, prims):
        self.nodes, self.prims = nodes, prims
        self.lines: list = []
        self.n_buffers = 0
        self.n_bool_buffers = 0
        self.n_memos = 0
        self.globals: dict = {"np": np, "rt": rt}
        self.indent = "    "
        self.lift_log: list = []      # locals lifted, in order (scoped by restriction)
        self.scopes: list = []

    def line(self, text):
        self.lines.append(self.indent + text)

    def const(self, obj, prefix):
        name = f"_{prefix}{len(self.globals)}"
        self.globals[name] = obj
        return name

    def buffer(self) -> str:
        self.n_buffers += 1
        return str(self.n_buffers - 1)

    def memo_slot(self) -> str:
        self.n_memos += 1
        return str(self.n_memos - 1)

    def bool_buffer(self) -> str:
        self.n_bool_buffers += 1
        return str(self.n_bool_buffers - 1)

    def on_edges(self, v: _Val, scalar_ok: bool = False) -> tuple:
        """(values name, validity name) of an argument of a field operation.

        ``scalar_ok``: the consumer (an arithmetic or comparison fast path)
        also takes a local that is the same at every device as one float
        (``rt.lift_uniform``), which spares the gather to the edges."""
        if v.kind == _FIELD:
            return v.name, v.name + "_k"
        if scalar_ok and v.lifted is None:
            if v.ulifted is None:
                v.ulifted = "U_" + v.name
                self.lift_log.append(v)
                self.line(f"{v.ulifted} = rt.lift_uniform(M, {v.name}, {self.buffer()})")
            return v.ulifted, "None"
        if v.lifted is None:
            v.lifted = "E_" + v.name
            self.lift_log.append(v)
            if v.ulifted is not None:
                self.line(f"{v.lifted} = rt.edges(M, {v.ulifted}, {v.name}, {self.buffer()})")
            else:
                self.line(f"{v.lifted} = rt.lift(M, {v.name}, {self.buffer()})")
        return v.lifted, "None"

    # a row comparison's summary is emitted where its value is first read
    # (``rt.summary_row`` may then answer from a later summary's minima)
    defer_rows = True

    def source(self) -> str:
        body = ["def _round(M, inp):", "    hood = M.hood", "    n = M.n", "    _V = M.views",
                "    _LT = M._literals"]
        self.pending: list = []     # (value, line) of deferred summaries, in order
        self.deferrable: set = set()  # folds whose last step a row summary may skip
        self.prepare()
        for node in self.nodes:
            self.node(node)
        self.flush()
        lines = [_DEFER.sub(lambda g: ", defer=True" if g[1] in self.deferrable else "", x)
                 for x in self.lines]
        return "\n".join(body + lines) + "\n"

    def flush(self) -> None:
        for _, text in self.pending:
            self.line(text)
        self.pending = []

    def prepare(self) -> None:
        """Hook: a subclass plans before emitting (``jit`` finds its regions)."""

    def node(self, node) -> None:
        if self.pending and (node.op in ("restrict", "unrestrict", "halt") or any(
                a is v for a in node.args for v, _ in self.pending)):
            self.flush()       # (read here, or its scope ends)
        getattr(self, "n_" + node.op)(node)

    # -- one method per node kind
    def n_halt(self, node):
        self.line(f"return {node.args[0].name}")

    def n_lit(self, node):
        k = node.info["k"]
        c = self.const(self._script.constants[k], "c")
        # (the kept value read in this frame, ``rt.literal``'s memo: one helper
        # call fewer a literal; made there the first time a size is seen)
        o = node.out.name
        self.line(f"{o} = _LT.get(({k}, n))")
        self.line(f"if {o} is None:")
        self.line(f"    {o} = rt.literal(M, {k}, {c}, n)")

    def n_dt(self, node):
        self.line(f"{node.out.name} = np.array(inp.dt, dtype=float)")

    def n_time(self, node):
        impl = self.const(node.info["p"].impl, "f")
        args = ", ".join(a.name for a in node.args)
        self.line(f"{node.out.name} = {impl}(inp.dt, {args})" if args else
                  f"{node.out.name} = {impl}(inp.dt)")

    def n_random(self, node):
        impl = self.const(node.info["p"].impl, "f")
        args = ", ".join(a.name for a in node.args) or "np.zeros(n)"
        self.line(f"{node.out.name} = {impl}(M.rng, {args})")

    def n_sense(self, node):
        name = node.info["p"].name
        args = "".join(a.name + ", " for a in node.args)
        self.line(f"{node.out.name} = inp.sensors({name!r}, ({args}))")

    def n_act(self, node):
        p = self.const(node.info["p"], "p")
        args = "".join(a.name + ", " for a in node.args)
        self.line(f"rt.act(M, {p}, {node.info['depth']}, ({args}))")

    def n_measure(self, node):
        impl = self.const(node.info["p"].impl, "f")
        o = node.out.name
        self.line(f"{o} = {impl}(hood)")
        self.line(f"{o}_k = rt.presence(M, inp, {node.info['slot']})")

    def n_restrict(self, node):
        i = len(self.scopes)
        test = node.args[0].name
        self.line(f"_outer{i} = M.mask")
        self.line(f"_inner{i} = rt.restrict(M, {test})")
        self.line(f"if _inner{i}.any():" if node.info["skip"] else "if True:")
        self.scopes.append(len(self.lift_log))
        self.indent += "    "
        self.line(f"M.mask = _inner{i}")

    def n_unrestrict(self, node):
        i = len(self.scopes) - 1
        o, body = node.out.name, node.args[0].name
        self.line(f"{o} = {body}")
        if node.out.kind == _FIELD:
            self.line(f"{o}_k = {body}_k")
        mark = self.scopes.pop()
        for v in self.lift_log[mark:]:        # lifted inside the body only
            v.lifted = v.ulifted = None
        del self.lift_log[mark:]
        self.line(f"M.mask = _outer{i}")
        self.indent = self.indent[:-4]
        if node.info["opened"].info["skip"]:
            c = self.const(self._script.constants[node.info["k"]], "c")
            self.line("else:")
            self.line(f"    {o} = rt.constant({c}, n)")

    def n_present(self, node):
        o = node.out.name
        vals, _ = self.on_edges(node.args[0])
        self.line(f"{o} = {vals}")
        self.line(f"{o}_k = rt.presence(M, inp, {node.info['slot']})")

    def n_nbr(self, node):
        o, slot, v = node.out.name, node.info["slot"], node.args[0].name
        first = node.info.get("again")
        if first is None:
            self.line(f"{o}, {o}_k = rt.nbr(M, inp, {slot}, {v}, {self.buffer()})")
            return
        p = first.out.name
        self.line(f"{o}, {o}_k = rt.nbr_again(M, inp, {slot}, {v}, {first.info['slot']}, "
                  f"{p}, {p}_k, {self.buffer()})")

    def n_feedback(self, node):
        # (outside every restriction the mask holds every row)
        self.line(f"{node.out.name} = rt.feedback(M, {node.info['slot']}, "
                  f"{node.args[0].name}, {not self.scopes})")

    def n_setstate(self, node):
        self.line(f"M.new_state[{node.info['slot']}] = ({node.args[0].name}, M.mask)")

    def n_prim(self, node):
        p, o, args = node.info["p"], node.out, node.args
        impl = self.const(p.impl, "f")
        if o.kind == _LOCAL:
            names = ", ".join(a.name for a in args)
            index = self._literal_index(p, args)
            if p.name in _ARITH and len(args) >= 2:
                self.line(f"{o.name} = rt.arith(np.{_ARITH[p.name]}, {impl}, None, "
                          f"{names})")
            elif index is not None:
                # (``rt.elt``'s tuple case in this frame: one helper call fewer)
                t = args[0].name
                self.line(f"{o.name} = ({t}[{index}] if type({t}) is tuple and len({t}) > {index} "
                          f"else rt.elt(M, {impl}, {index}, {names}))")
            elif p.name in _NTH and len(args) == 1:
                # (``1st``/``2nd``/``3rd`` of a tuple that long read here, else the table's)
                t, k = args[0].name, _NTH[p.name]
                self.line(f"{o.name} = ({t}[{k}] if type({t}) is tuple and len({t}) > {k} "
                          f"else {impl}({t}))")
            elif p.name == "mux" and len(args) == 3:
                self.line(f"{o.name} = rt.mux(M, {impl}, {names})")
            else:
                self.line(f"{o.name} = {impl}({names})")
            return
        if self._row_compare(node):
            return
        fast = (p.name in _ARITH or p.name in _CMP) and len(args) >= 2
        edges = [self.on_edges(a, scalar_ok=fast) for a in args]
        vals = ", ".join(e[0] for e in edges)
        oks = [e[1] for e in edges]
        if p.name == "mux" and len(args) == 3:
            self.line(f"{o.name}_k = rt.mux_valid({edges[0][0]}, {', '.join(oks)})")
        else:
            # (an argument present everywhere, None, drops out of the AND here)
            real = [k for k in oks if k != "None"]
            self.line(f"{o.name}_k = rt.both({', '.join(real)})" if len(real) > 1 else
                      f"{o.name}_k = {real[0] if real else 'None'}")
        if p.name in _CMP and len(args) == 2 and self._bool_consumer(o):
            o.cmp = (_CMP[p.name], impl, vals)
            self.line(f"{o.name}_b, {o.name} = rt.compare_bool(M, {self.bool_buffer()}, "
                      f"np.{_CMP[p.name]}, {impl}, {vals})")
            return
        if p.name in _ARITH and len(args) >= 2:
            o.buffered = True
            part = f", partial=_V[{self.buffer()}]" if len(args) > 2 else ""
            if len(args) == 3 and p.name == "+":
                part += f"<<defer {o.name}>>"    # (filled in by source)
            self.line(f"{o.name} = rt.arith_edges(M, {self.memo_slot()}, "
                      f"np.{_ARITH[p.name]}, {impl}, _V[{self.buffer()}], {vals}{part})")
        elif p.name in _CMP and len(args) == 2:
            o.buffered = True
            self.line(f"{o.name} = rt.compare(M, {self.bool_buffer()}, "
                      f"_V[{self.buffer()}], np.{_CMP[p.name]}, {impl}, {vals})")
        else:
            self.line(f"{o.name} = {impl}({vals})")

    def _literal_index(self, p, args):
        """The index of ``(elt t k)`` whose ``k`` is a literal (checked as the
        table checks it, once), else None."""
        if p.name != "elt" or len(args) != 2 or args[1].node is None \
                or args[1].node.op != "lit":
            return None
        from ...language.prim_impl._base import uniform_int

        c = self._script.constants[args[1].node.info["k"]]
        if isinstance(c, tuple):
            return None
        try:
            k = uniform_int(np.array([float(c)]), "elt index")
        except Exception:   # noqa: BLE001 - the table raises it at run time
            return None
        return k if k >= 0 else None

    def _row_compare(self, node) -> bool:
        """A field below a local (``(< f l)``, ``(<= f l)``, ``(> l f)``,
        ``(>= l f)``) read only by a max- or any-hood(+): left for the summary
        to compute with the local unlifted (``rt.summary_row``), which needs
        only each row's least value of the field. Whether it is (and the
        ``o.cmp`` the summary reads) or not."""
        p, o, args = node.info["p"], node.out, node.args
        if p.name not in ("<", "<=", ">", ">=") or len(args) != 2 or not self._bool_consumer(o):
            return False
        if self._summary_of(o).info["p"].name not in _ROW_SUMMARIES:
            return False
        local_left = args[0].kind == _LOCAL
        loc, fld = (args[0], args[1]) if local_left else (args[1], args[0])
        if (loc.kind != _LOCAL or fld.kind != _FIELD or local_left != (p.name in (">", ">="))
                or loc.lifted is not None or loc.ulifted is not None):
            return False
        impl = self.const(p.impl, "f")
        self.line(f"{o.name}_k = {fld.name}_k")
        own = fld.buffered and fld.uses == 1
        o.cmp = ("row", _CMP[p.name], impl, fld.name, loc.name, local_left, own)
        if own and self.defer_rows and self._summary_of(o).info["p"].name.endswith("+"):
            # a + summary's field, read by nothing else: its fold's last step
            # may be left to the summary (``rt.arith_edges``' ``defer``)
            self.deferrable.add(fld.name)
        return True

    def _summary_of(self, v: _Val):
        for node in self.nodes:
            if node.op == "summary" and node.args and node.args[0] is v:
                return node
        return None

    def _bool_consumer(self, v: _Val) -> bool:
        if v.uses != 1:
            return False
        for node in self.nodes:
            if node.op == "summary" and node.args and node.args[0] is v:
                return node.info["p"].name in _BOOL_SUMMARIES and len(node.args) == 1
        return False

    def n_summary(self, node):
        p, o, args = node.info["p"], node.out, node.args
        impl = self.const(p.impl, "f")
        f = args[0]
        fv, fk = self.on_edges(f)
        rest = "".join(", " + a.name for a in args[1:])
        if f.cmp is not None and f.cmp[0] == "row":
            how, plus = _BOOL_SUMMARIES[p.name]
            _, ufunc, cimpl, fld, loc, left, own = f.cmp
            text = (f"{o.name} = rt.summary_row(M, {how!r}, {plus}, {own}, "
                    f"{self.bool_buffer()}, {self.buffer()}, np.{ufunc}, {cimpl}, {left}, "
                    f"{fld}, {loc}, {fk}, {impl})")
            if self.defer_rows:
                self.pending.append((o, text))
            else:
                self.line(text)
        elif f.cmp is not None:
            how, plus = _BOOL_SUMMARIES[p.name]
            self.line(f"{o.name} = rt.summary_bool(M, {how!r}, {plus}, {fv}_b, {fk}, "
                      f"{impl}, {fv})")
        elif p.name in _SUMMARIES and len(args) == 1:
            ufunc, ident, plus = _SUMMARIES[p.name]
            own = f.buffered and f.uses == 1
            self.line(f"{o.name} = rt.summary(M, np.{ufunc}, {self.const(float(ident), 'i')}, "
                      f"{plus}, {own}, {impl}, {fv}, {fk}, {self.memo_slot()})")
        else:
            self.line(f"{o.name} = rt.summary_generic(M, {impl}, {fv}, {fk}{rest})")


def translate(script, prims, emitter=None):
    """``(function, buffers, bool buffers, source, draws)`` of a script, or
    raise ``Uncovered``."""
    try:
        builder = _Builder(script, prims)
        nodes = builder.build()
        em = (emitter or _Emitter)(nodes, prims)
        em._script = script
        src = em.source()
        namespace = dict(em.globals)
        code = compile(src, f"<fused {script.filename}>", "exec")
    except (SyntaxError, RecursionError, MemoryError) as e:
        # a script nested past Python's own limits (about 100 indented
        # blocks: deeply nested ifs) runs on the interpreter instead
        raise Uncovered(f"its translation is past Python's limits ({type(e).__name__})") \
            from None
    exec(code, namespace)  # noqa: S102
    return namespace["_round"], em.n_buffers, em.n_bool_buffers, src, builder.random


# ---------------------------------------------------------------- the machine

class FusedMachine(Machine):
    """A ``Machine`` whose rounds run the script's fused translation.

    Same constructor, same ``step(RoundInput) -> RoundOutput``, same
    ``state``; ``covered`` tells whether the script was translated
    (otherwise every round runs on the interpreter), ``fallbacks`` how many
    rounds were re-run on the interpreter.
    """

    backend = "fused"

    def __init__(self, script, rng=None, *, trace=None, trace_out=None):
        super().__init__(script, rng, trace=trace, trace_out=trace_out)
        self.fallbacks = 0
        self.fused_rounds = 0
        self._buffers: list = []
        self._bool_buffers: list = []
        self._literals: dict = {}      # (constant, rows) -> read-only value
        self._invariants: dict = {}    # call site -> (operands, result)
        self._inv_last: dict = {}      # call site -> its last (operands, result, edges)
        self._literal_base: dict = {}  # constant -> (rows, read-only value)
        self._uniform: dict = {}       # lift site -> (bits, float) of its last uniform local
        self._bits_skip: dict = {}     # summary site -> calls left without rt._min_by_bits
        self._folds: dict = {}         # id(edge buffer) -> (step, buffer, first step, last operand)
        self._least: dict = {}         # id(field) -> (step, field, its + summary's minima by bits)
        self._off_self: dict = {}      # id(kept operand) -> (operand, its one value off the self edges)
        self._views_edges = -1
        self._ones = np.ones(0, dtype=bool)   # the all-true mask copied each round
        self._last_info = None         # the last batch's rt.HoodInfo
        self.views, self.bool_views = [], []
        try:
            self._fn, nb, nbb, self.fused_source, self._draws = translate(
                script, self.prims, self._emitter())
        except Uncovered as e:
            self._fn, nb, nbb, self.fused_source, self._draws = None, 0, 0, None, False
            self.uncovered = str(e)
        else:
            self.uncovered = None
        self._n_buf, self._n_bool = nb, nbb

    def _emitter(self):
        return _Emitter

    @property
    def covered(self) -> bool:
        return self._fn is not None

    def buf(self, i: int) -> np.ndarray:
        """Edge buffer ``i`` (float64) for this batch's edges."""
        return self.views[i]

    def bool_buf(self, i: int) -> np.ndarray:
        return self.bool_views[i]

    def _prepare(self, inp) -> None:
        hood = inp.hood
        e = hood.n_edges
        if e != self._views_edges:
            # the buffers' views over this batch's edges, kept while the batch
            # size is (every round of a synchronous platform)
            # (grown by a quarter at least: a table platform's batches grow
            # by a few edges at a time, each growth a fresh allocation)
            if self._n_buf and (not self._buffers or self._buffers[0].shape[0] < e):
                size = max(e, self._buffers[0].shape[0] * 5 // 4) if self._buffers else e
                self._buffers = []
                self._buffers = [np.empty(size) for _ in range(self._n_buf)]
            if self._n_bool and (not self._bool_buffers or self._bool_buffers[0].shape[0] < e):
                size = (max(e, self._bool_buffers[0].shape[0] * 5 // 4) if self._bool_buffers
                        else e)
                self._bool_buffers = []
                self._bool_buffers = [np.empty(size, dtype=bool) for _ in range(self._n_bool)]
            self.views = [b[:e] for b in self._buffers]
            self.bool_views = [b[:e] for b in self._bool_buffers]
            self._views_edges = e
        n = hood.n
        self.inp, self.hood, self.n, self.rows = inp, hood, n, n
        self.n_edges = e
        info = self._last_info
        if info is None or info.indptr is not hood.indptr or info.is_self is not hood.is_self:
            # (a recurring batch hands the same structure back: no memo look-up)
            info = self._last_info = rt.hood_info(self, hood)
        self.hood_info = info
        self.self_idx = info.self_idx
        first = inp.first
        if first is not None:
            # (``is`` the dtype: a comparison with np.bool_ converts it first, a
            # bool array of another dtype object is asarray'd to itself)
            if type(first) is not np.ndarray or first.dtype is not _BOOL:
                first = np.asarray(first, dtype=bool)
            self.first = first
            self.any_first = nonzero_count(first) != 0
        else:
            self.first, self.any_first = np.zeros(n, dtype=bool), False
        ones = self._ones
        if ones.shape[0] != n:
            ones = self._ones = np.ones(n, dtype=bool)
            ones.flags.writeable = False
        # (a fresh all-true mask a round, as np.ones gives, by one copy of a
        # kept one: np.ones is an allocation and a fill behind a Python wrapper)
        self.mask = ones.copy()
        self.exports, self.new_state, self.actuations = {}, {}, []
        self.fn_depth = 0
        self._pairs = {}      # this round's n-ary first steps (rt.arith_edges)

    def step(self, inp):
        if self._fn is None or self.trace or inp.hood.n == 0:
            return super().step(inp)
        # a round re-run on the interpreter must draw the same random numbers
        saved = self.rng.bit_generator.state if self._draws else None
        try:
            self._prepare(inp)
            quiet = quiet_on()   # (np.errstate(all="ignore")'s, without its object)
            try:
                value = self._fn(self, inp)
                actuators = (resolve_actuations(self.actuations, self.n) if self.actuations
                             else {})
            finally:
                quiet_off(quiet)
        except Exception:   # noqa: BLE001 - the interpreter gives the located error
            self.fallbacks += 1
            if self.fallbacks >= 8 and self.fallbacks > self.fused_rounds:
                # a program whose rounds keep failing here (a value-dependent
                # fault outside a restriction's domain, which the interpreter
                # retries on the domain alone) is left to the interpreter
                self._fn = None
            if saved is not None:
                self.rng.bit_generator.state = saved
            return super().step(inp)
        self.fused_rounds += 1
        self.state = BatchState(self.new_state)
        # the round's inputs let go now, not at the next round: the driver
        # frees its edge arrays (and the allocator reuses them) as it goes on
        self.inp = self.hood = None
        self._pairs.clear()
        return RoundOutput(value=value, exports=self.exports, actuators=actuators)


__all__ = ["FusedMachine", "translate", "Uncovered"]
