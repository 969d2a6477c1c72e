"""Pointwise tails of the numba backend: a run of per-device operations on
locals compiled into one loop.

Around a program's summaries the fused code still runs its per-device
operations one numpy call each: distance-to's round, after its group
kernel, makes ``(tup d' 0)``, four arithmetics for the rising branch, a
``tup`` and two ``mux`` of pairs (about ten calls, each a pass over the
batch's rows: at 10^3 devices a call's overhead, at 10^6 a memory-bound
pass). Here a *tail* — a run of such operations (``+ - * /``, ``neg``,
``max``/``min``, comparisons, ``not``, ``abs``, the boolean ``mux``
combinators, ``mux``, and ``tup``/``elt``/``1st`` which only shape the
values) — becomes one numba loop that computes each device's values in
registers and writes the run's results once.

Which nodes: in program order, every such operation on locals joins the
open tail; any other node that reads none of its values runs where it is
(a sensor, a literal, the group kernel), since the tail's operations are
pure and may run later; the first node that reads one of its values (a
feedback's state, the program's value, a field's lift), or a restriction's
edge, closes it: it runs there, before that node. A tail with fewer than
two operations that compute (a ``tup`` computes nothing) is left to numpy.
Tuples are resolved at translation time (the structure each value has,
inferred from literals and ``tup``; every operand's checked each round):
in the kernel each leaf is one float.

Same bits as numpy: every operation is the table's on float64 in the
table's order (n-ary operators fold left to right; ``max``/``min`` are
numpy's rule, ``_max``/``_min``; a comparison is 1.0/0.0; a bool operand
is its float, as ``arr`` makes it; ``error_model="numpy"``: a division by
zero is inf or nan, no exception; no ``fastmath``: no contraction, no
reassociation). A literal is compiled in by its ``repr`` (which reads back as the same double, -0.0 included; a nan
literal is passed as an operand instead). An IEEE operation of numbers
has one correctly rounded result, so every result that is not a nan has
numpy's bits; a nan's payload and sign are the compiler's choice (LLVM may
swap the operands of ``+``, whose nan is the first's on x86), and a nan
that is not a result (compared, or not chosen by a mux) changes no other
value. So the kernel counts the nans it writes, and a round that writes
any runs the numpy code instead (its own results thrown away): the same
bits either way. Every operand a kernel reads must be a float64 (or bool)
column of the batch's rows, every tuple of the inferred structure;
otherwise the round runs the numpy code, unchanged. A value the tail
only passes on (``(tup d 0)``'s ``d``) is the operand itself, not a copy,
as numpy's code hands it on.
"""

from __future__ import annotations

import numpy as np

from ...runtime import constant

# operations that compute: name -> (min args, max args)
_WORK = {"+": (2, None), "-": (1, None), "*": (2, None), "/": (1, None), "neg": (1, 1),
         "max": (2, None), "min": (2, None), "abs": (1, 1), "=": (2, 2), "<": (2, 2),
         ">": (2, 2), "<=": (2, 2), ">=": (2, 2), "is-zero": (1, 1), "is-neg": (1, 1),
         "is-pos": (1, 1), "not": (1, 1), "xor": (2, 2), "muxand": (1, None),
         "muxor": (1, None), "mux": (3, 3)}
# operations that only shape values: name -> the element they take (tup: None)
_SHAPE = {"tup": None, "elt": "k", "1st": 0, "2nd": 1, "3rd": 2}
_S = "S"       # the structure of a scalar leaf (a column over the rows)


_NOT_LITERAL = object()


def _literal(c):
    """A literal's value as a column of one row, or ``_NOT_LITERAL``."""
    try:
        return constant(c, 1)
    except Exception:   # noqa: BLE001 - not a literal a column is made of
        return _NOT_LITERAL


def _struct_of_constant(c):
    """(structure, leaf floats) of a literal, or None where a leaf is a nan
    (its payload is not written in source) or the literal no number."""
    v = _literal(c)
    return None if v is _NOT_LITERAL else _struct_leaves(v)


def _shape_of_constant(c):
    """The structure of a literal a kernel takes as an operand (a nan in it)."""
    v = _literal(c)
    return _S if v is _NOT_LITERAL else _shape(v)


def _shape(v):
    return tuple(_shape(x) for x in v) if isinstance(v, tuple) else _S


def _struct_leaves(v):
    if isinstance(v, tuple):
        parts = [_struct_leaves(x) for x in v]
        if not parts or any(p is None for p in parts):
            return None
        return tuple(p[0] for p in parts), tuple(p[1] for p in parts)
    x = float(v[0])
    if x != x:
        return None
    return _S, x


def _float_source(x: float) -> str:
    if x == float("inf"):
        return "np.inf"
    if x == float("-inf"):
        return "(-np.inf)"
    # (repr gives back the same double, -0.0 included)
    return f"({x!r})"


def op_source(name: str, a: list) -> str:
    """One operation's expression on leaf expressions ``a`` (floats): a
    tail's per device, and a region's per edge (``jit._OPS``, a subset)."""
    if name in ("+", "*", "-", "/") and len(a) > 1:
        out = a[0]
        for x in a[1:]:
            out = f"({out} {name} {x})"
        return out
    if name in ("-", "neg"):
        return f"(-{a[0]})"
    if name == "/":
        return f"(1.0 / {a[0]})"
    if name in ("max", "min"):
        out = a[0]
        for x in a[1:]:
            # numpy's maximum/minimum: the first if it wins or is nan, else the second
            out = f"_{name}({out}, {x})"
        return out
    if name in ("<", "<=", ">", ">="):
        return f"(1.0 if {a[0]} {name} {a[1]} else 0.0)"
    if name == "=":
        return f"(1.0 if {a[0]} == {a[1]} else 0.0)"
    if name == "abs":
        return f"abs({a[0]})"
    if name in ("is-zero", "not"):
        return f"(1.0 if {a[0]} == 0.0 else 0.0)"
    if name == "is-neg":
        return f"(1.0 if {a[0]} < 0.0 else 0.0)"
    if name == "is-pos":
        return f"(1.0 if {a[0]} > 0.0 else 0.0)"
    if name == "xor":
        return f"(1.0 if ({a[0]} != 0.0) != ({a[1]} != 0.0) else 0.0)"
    join = " and " if name == "muxand" else " or "
    return "(1.0 if " + join.join(f"{x} != 0.0" for x in a) + " else 0.0)"


class _Leaf:
    """A scalar leaf of a value inside a tail: a kernel temporary ("t",
    its name), a literal's float compiled in ("k": the float, the literal's
    value and the leaf's path in it) or an operand's leaf ("in": the value,
    the path)."""

    __slots__ = ("kind", "a", "b", "c")

    def __init__(self, kind, a, b=None, c=None):
        self.kind, self.a, self.b, self.c = kind, a, b, c


class Tail:
    """One tail: its nodes, where it runs, its operands and results."""

    def __init__(self):
        self.members: list = []      # prim nodes, program order
        self.at = None               # the node it runs before
        self.work = 0                # members that compute
        self.inputs: list = []       # operand values (not the tail's, not inlined literals)
        self.lits: list = []         # literal nodes run only in the numpy code
        self.needed_lits: set = set()    # literal vals an output hands on as they are
        self.spec: tuple = ()        # per input: its structure, kernel leaves True
        self.kernel_leaves: list = []    # (input index, path) read by the kernel
        self.lines: list = []        # the kernel's per-row statements
        self.outs: list = []         # temporaries written out, in order
        self.results: list = []      # (val, Python expression of its value)


class Planner:
    """Finds a script's tails (``_JitEmitter.prepare``)."""

    def __init__(self, nodes, constants, literal_index, max_min: bool):
        self.nodes = nodes
        self.script_constants = constants
        self.literal_index = literal_index
        self.max_min = max_min
        self.struct: dict = {}       # id(val) -> structure
        self.consts: dict = {}       # id(val of a literal) -> (structure, floats) or None

    def plan(self) -> list:
        users: dict = {}
        for node in self.nodes:
            for a in node.args:
                users.setdefault(id(a), []).append(node)
        tails, cur = [], Tail()
        for node in self.nodes:
            self._infer(node)
            if self._member(node):
                cur.members.append(node)
                continue
            inside = {id(n.out) for n in cur.members}
            if cur.members and (node.op in ("restrict", "unrestrict")
                                or any(id(a) in inside for a in node.args)):
                cur.at = node
                tails.append(cur)
                cur = Tail()
        kept = [t for t in tails if self._finish(t, users)]
        # a literal read only by one tail's kernel is made only by its numpy code
        member_of = {id(n): t for t in kept for n in t.members}
        for node in self.nodes:
            if node.op != "lit":
                continue
            us = users.get(id(node.out), [])
            owners = {id(member_of.get(id(u))) for u in us}
            t = member_of.get(id(us[0])) if us else None
            if (t is not None and owners == {id(t)} and id(node.out) not in t.needed_lits
                    and not any(a is node.out for a in t.inputs)):
                t.lits.append(node)
        return kept

    # -- structures
    def _infer(self, node) -> None:
        out = node.out
        if out is None:
            return
        if node.op == "lit":
            c = self._constant(node)
            got = self.consts[id(out)] = _struct_of_constant(c)
            self.struct[id(out)] = got[0] if got is not None else _shape_of_constant(c)
            return
        s = _S
        if node.op == "feedback" or node.op == "unrestrict":
            s = self.struct.get(id(node.args[0]), _S)
        elif node.op == "prim" and out.kind == "L":
            s = self._prim_struct(node)
            if s is None:
                s = _S
        self.struct[id(out)] = s

    def _prim_struct(self, node):
        """The structure of a pointwise operation's value, None where the
        tail does not take it (a shape the table pads or rejects)."""
        name, args = node.info["p"].name, node.args
        ss = [self.struct.get(id(a), _S) for a in args]
        if name in _WORK:
            lo, hi = _WORK[name]
            if len(args) < lo or (hi is not None and len(args) > hi):
                return None
            if name == "mux":
                return ss[1] if ss[0] == _S and ss[1] == ss[2] else None
            return _S if all(s == _S for s in ss) else None
        if name not in _SHAPE:
            return None
        if name == "tup":
            return tuple(ss) if args else None
        k = _SHAPE[name]
        if k == "k":
            k = self.literal_index(node.info["p"], args)
            if k is None or len(args) != 2:
                return None
        elif len(args) != 1:
            return None
        s = ss[0]
        return s[k] if isinstance(s, tuple) and k < len(s) else None

    def _member(self, node) -> bool:
        if node.op != "prim" or node.out is None or node.out.kind != "L":
            return False
        name = node.info["p"].name
        if name in ("max", "min") and not self.max_min:
            return False
        return self._prim_struct(node) is not None

    def _constant(self, node):
        return self.script_constants[node.info["k"]]

    # -- a tail's kernel
    def _finish(self, tail, users) -> bool:
        """Resolve ``tail``'s values leaf by leaf into kernel statements;
        False where it is not worth a kernel (or computes nothing written)."""
        tail.work = sum(1 for n in tail.members if n.info["p"].name in _WORK)
        if tail.work < 2:
            return False
        sym: dict = {}        # id(val) -> tree of leaves
        inputs: list = []
        kernel_leaves: dict = {}     # (input index, path) -> kernel name
        lines: list = []

        def leaf_of(v, k, path):
            if isinstance(k, tuple):
                return tuple(leaf_of(v, x, path + (i,)) for i, x in enumerate(k))
            return _Leaf("in", v, path)

        def value(v):
            hit = sym.get(id(v))
            if hit is not None:
                return hit
            const = self.consts.get(id(v)) if v.node is not None and v.node.op == "lit" else None
            if const is not None:
                tree = _const_tree(v, const[0], const[1], ())
            else:
                if not any(x is v for x in inputs):
                    inputs.append(v)
                tree = leaf_of(v, self.struct.get(id(v), _S), ())
            sym[id(v)] = tree
            return tree

        def expr(leaf):
            kind = leaf.kind
            if kind == "t":
                return leaf.a
            if kind == "k":
                return _float_source(leaf.a)
            key = (id(leaf.a), leaf.b)
            name = kernel_leaves.get(key)
            if name is None:
                name = kernel_leaves[key] = f"x{len(kernel_leaves)}"
            return name

        temps = 0

        def temp(text):
            nonlocal temps
            name = f"t{temps}"
            temps += 1
            lines.append(f"{name} = {text}")
            return _Leaf("t", name)

        def muxed(test, a, b):
            if isinstance(a, tuple):
                return tuple(muxed(test, x, y) for x, y in zip(a, b))
            return temp(f"{expr(a)} if {test} else {expr(b)}")

        for node in tail.members:
            name, args = node.info["p"].name, node.args
            if name in _SHAPE:
                if name == "tup":
                    tree = tuple(value(a) for a in args)
                else:
                    k = _SHAPE[name]
                    k = self.literal_index(node.info["p"], args) if k == "k" else k
                    tree = value(args[0])[k]
            elif name == "mux":
                c = temp(f"{expr(value(args[0]))} != 0.0")
                tree = muxed(c.a, value(args[1]), value(args[2]))
            else:
                tree = temp(op_source(name, [expr(value(a)) for a in args]))
            sym[id(node.out)] = tree
        outs: dict = {}
        inside = {id(m) for m in tail.members}
        for node in tail.members:
            v = node.out
            if all(id(u) in inside for u in users.get(id(v), [])):
                continue        # (read only inside the tail)
            tail.results.append((v, self._python(sym[id(v)], outs, tail)))
        if not outs:
            return False
        # the operands in order; the kernel's leaves among them, in their order
        tail.inputs = inputs
        tail.spec = tuple(_spec(v, self.struct.get(id(v), _S), (), kernel_leaves)
                          for v in inputs)
        order = []
        for v in inputs:
            _leaf_order(v, self.struct.get(id(v), _S), (), kernel_leaves, order)
        tail.kernel_leaves = [kernel_leaves[k] for k in order]
        tail.lines = lines
        tail.outs = list(outs)
        return True

    def _python(self, tree, outs: dict, tail) -> str:
        """The Python expression of a result from the kernel's outputs
        (``_o[k]``) and the operands or literals it hands on as they are."""
        if isinstance(tree, tuple):
            parts = [self._python(x, outs, tail) for x in tree]
            return "(" + "".join(p + ", " for p in parts) + ")"
        kind = tree.kind
        if kind == "t":
            k = outs.setdefault(tree.a, len(outs))
            return f"{{o}}[{k}]"
        if kind == "k":            # (a literal handed on: its read-only value)
            v, path = tree.b, tree.c
            tail.needed_lits.add(id(v))
        else:
            v, path = tree.a, tree.b
        return v.name + "".join(f"[{i}]" for i in path)


def _const_tree(v, struct, floats, path):
    if isinstance(struct, tuple):
        return tuple(_const_tree(v, s, f, path + (i,))
                     for i, (s, f) in enumerate(zip(struct, floats)))
    return _Leaf("k", floats, v, path)


def _spec(v, struct, path, kernel_leaves):
    """What the check asks of an operand: its structure, True at a leaf the
    kernel reads (a column), False at one only handed on (anything)."""
    if isinstance(struct, tuple):
        return tuple(_spec(v, s, path + (i,), kernel_leaves) for i, s in enumerate(struct))
    return (id(v), path) in kernel_leaves


def _leaf_order(v, struct, path, kernel_leaves, order):
    if isinstance(struct, tuple):
        for i, s in enumerate(struct):
            _leaf_order(v, s, path + (i,), kernel_leaves, order)
    elif (id(v), path) in kernel_leaves:
        order.append((id(v), path))


def kernel_source(tail, prelude: str) -> str:
    """The numba source of a tail's kernel: its leaves' columns in, one
    output column per result leaf it computes; returns the nans written."""
    ins = tail.kernel_leaves
    outs = tail.outs
    params = [f"l{j}" for j in range(len(ins))] + [f"o{k}" for k in range(len(outs))]
    sig = ", ".join(["_F"] * len(ins) + ["_OUT"] * len(outs))
    body = [f"        {x} = l{j}[i]" for j, x in enumerate(ins)]
    body += [f"        {line}" for line in tail.lines]
    for k, t in enumerate(outs):
        body += [f"        o{k}[i] = {t}", f"        if {t} != {t}:", "            nans += 1"]
    lines = [f"@njit(types.int64({sig}), error_model='numpy', cache=True, nogil=True)",
             f"def _kernel({', '.join(params)}):",
             "    nans = 0",
             "    for i in range(o0.shape[0]):",
             *body,
             "    return nans"]
    return prelude + "\n".join(lines) + "\n"


_F64 = np.dtype(np.float64)


def _column(v, n):
    """A kernel's leaf: a float64 C-contiguous column of ``n`` rows (a bool
    or strided one as its float64 copy: ``arr``'s values), else None."""
    if type(v) is not np.ndarray or v.ndim != 1 or v.shape[0] != n:
        return None
    if v.dtype == _F64:
        return v if v.flags.c_contiguous else np.ascontiguousarray(v)
    if v.dtype == np.bool_:
        return v.astype(np.float64)
    return None


def _walk(v, spec, n, out) -> bool:
    if type(spec) is tuple:
        if type(v) is not tuple or len(v) != len(spec):
            return False
        for x, s in zip(v, spec):
            if not _walk(x, s, n, out):
                return False
        return True
    if spec:
        c = _column(v, n)
        if c is None:
            return False
        out.append(c)
    return True


def tail_args(m, values, spec):
    """The kernel's operand columns of a tail in this round, or None where
    the numpy code runs (a small batch on ``auto``, an operand not of the
    structure the tail was compiled for, a leaf not a column)."""
    if not m.use_jit:
        return None
    n, out = m.n, []
    for v, s in zip(values, spec):
        if s is True and type(v) is np.ndarray and v.dtype == _F64 and v.ndim == 1 \
                and v.shape[0] == n and v.flags.c_contiguous:
            out.append(v)      # (the common case: a float column, asked in this frame)
        elif not _walk(v, s, n, out):
            return None
    return out


def entry_point(fn):
    """The compiled code behind a kernel's numba dispatcher: its one
    overload's entry point, which unboxes the operands without the
    dispatcher's typing and overload look-up (about 1.5 of a 20-operand
    group kernel's 3.7 us a call); ``fn`` itself where it has not exactly
    one overload (every kernel here is compiled for one signature) or numba
    keeps it elsewhere. The entry point does not type its operands: only
    a fast path that has checked each one for the kernel's types calls it."""
    try:
        overloads = fn.overloads
        if len(overloads) == 1:
            ep = next(iter(overloads.values())).entry_point
            if callable(ep):
                return ep
    except Exception:  # noqa: BLE001 - another numba: the dispatcher
        pass
    return fn


class LazyTail:
    """A tail's kernel, compiled (or loaded from numba's cache) at load or
    on first use, as a region's; ``entry`` is what the round calls."""

    def __init__(self, source: str, n_in: int, n_out: int, spec: tuple):
        self.source, self.n_in, self.n_out, self.spec = source, n_in, n_out, spec
        self.fn = None
        self.ep = None      # (its entry point, ``entry_point``: the checked call's)
        self.calls = 0
        self.entry = self._entry()

    def kernel(self):
        if self.fn is None:
            from .jit import load_kernel

            fn = load_kernel(self.source)
            fn(*[np.zeros(1) for _ in range(self.n_in)],
               *[np.empty(1) for _ in range(self.n_out)])
            self.fn = fn
            self.ep = entry_point(fn)
        return self.fn

    def kernel_ep(self):
        """``kernel``'s entry point (``entry_point``), loaded if need be."""
        self.kernel()
        return self.ep

    def call(self, m, args):
        """The tail's output columns, or None where it wrote a nan (the numpy
        code then runs: a nan's bits are numpy's there)."""
        if args is None:
            return None
        n = m.n
        outs = [np.empty(n) for _ in range(self.n_out)]
        if (self.fn or self.kernel())(*args, *outs):
            return None
        self.calls += 1
        return outs

    def _entry(self):
        """``entry(M, *operands)``: ``call(M, tail_args(M, operands, spec))``,
        with, where every operand is one leaf the kernel reads, the common
        case (float64 columns of the batch's rows) tested in one generated
        frame and the outputs made there (a round at 10^3 devices pays about
        a microsecond a Python call)."""
        k = len(self.spec)
        names = [f"a{j}" for j in range(k)]
        params = ", ".join(["M"] + names)
        if k == 0 or any(s is not True for s in self.spec):
            src = (f"def entry({params}):\n"
                   "    if not M.use_jit:\n"
                   "        return None\n"
                   f"    return T.call(M, tail_args(M, ({''.join(x + ', ' for x in names)}), "
                   "T.spec))\n")
        else:
            tests = " and ".join(f"type({a}) is nd and {a}.dtype is F64 and {a}.shape == s "
                                 f"and {a}.flags.c_contiguous" for a in names)
            outs = [f"o{j}" for j in range(self.n_out)]
            src = "\n".join([
                f"def entry({params}):",
                "    if not M.use_jit:",
                "        return None",
                "    n = M.n",
                "    s = (n,)",
                f"    if {tests}:",
                *[f"        {o} = empty(n)" for o in outs],
                # (every operand a float64 C column of n rows, every output fresh:
                # the kernel's types, so its entry point, ``entry_point``)
                f"        if (T.ep or T.kernel_ep())({', '.join(names + outs)}):",
                "            return None",
                "        T.calls += 1",
                f"        return ({''.join(o + ', ' for o in outs)})",
                f"    return T.call(M, tail_args(M, ({''.join(x + ', ' for x in names)}), "
                "T.spec))", ""])
        ns = {"T": self, "nd": np.ndarray, "F64": _F64, "empty": np.empty,
              "tail_args": tail_args}
        exec(compile(src, "<tail entry>", "exec"), ns)  # noqa: S102
        return ns["entry"]
