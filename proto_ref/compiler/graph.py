"""The compiler's dataflow-graph IR.

A program becomes a graph of immutable operator nodes: ``Const`` (a
constant), ``Ref`` (an edge to the value bound by an enclosing ``Bind``,
lambda parameter or feedback variable), ``Op`` (a primitive of the one
table applied to its input edges), ``Bind`` (a shared value: every ``Ref``
to its name is an edge to the same node), ``Lam``/``Apply`` (functions,
gone after inlining except as arguments of higher-order primitives),
``Restrict`` (a sub-graph evaluated on a domain only), ``Feedback`` (a
state-carrying loop: ``rep``/``delay``/``letfed``) and ``Nbr`` (an export
to the neighbours). Trees with ``Bind`` sharing are the graph: a ``Bind``
is a node with several consumers.

Binder names are made unique when the graph is built (``name#k``), so
passes never capture. Every node carries its source span and, after
inference, its type (both ignored by equality).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ..language import core
from ..language.errors import NO_SPAN, InternalError, ProtoFormError, ProtoNameError, Span
from ..language.primitives import lookup


@dataclass(frozen=True)
class GNode:
    span: Span = field(default=NO_SPAN, compare=False, repr=False, kw_only=True)
    type: Any = field(default=None, compare=False, repr=False, kw_only=True)
    # Depth of the node in the program with every call expanded in place
    # (as the reference counts it); the actuator conflict rule uses it.
    depth: int = field(default=0, compare=False, repr=False, kw_only=True)


@dataclass(frozen=True)
class Const(GNode):
    value: Any                  # float, core.Symbol, or tuple of constants


@dataclass(frozen=True)
class Ref(GNode):
    name: str


@dataclass(frozen=True)
class Global(GNode):
    """A reference to a top-level ``def`` (only as a function, before inlining)."""

    name: str


@dataclass(frozen=True)
class Op(GNode):
    op: str                     # canonical primitive name
    args: tuple = ()


@dataclass(frozen=True)
class Bind(GNode):
    name: str
    value: GNode
    body: GNode


@dataclass(frozen=True)
class Lam(GNode):
    params: tuple
    body: GNode


@dataclass(frozen=True)
class Apply(GNode):
    fn: GNode
    args: tuple = ()


@dataclass(frozen=True)
class Restrict(GNode):
    domain: GNode
    body: GNode


@dataclass(frozen=True)
class Feedback(GNode):
    var: str
    init: GNode
    evolve: GNode


@dataclass(frozen=True)
class Nbr(GNode):
    body: GNode


@dataclass(frozen=True)
class Graph:
    """A whole program: its functions (by name) and its main graph."""

    defs: dict
    main: GNode
    filename: str = "<expr>"

    def replace_main(self, main: GNode, defs=None) -> "Graph":
        return Graph(self.defs if defs is None else defs, main, self.filename)


def children(n: GNode) -> tuple:
    if isinstance(n, (Const, Ref, Global)):
        return ()
    if isinstance(n, Op):
        return n.args
    if isinstance(n, Bind):
        return (n.value, n.body)
    if isinstance(n, Lam):
        return (n.body,)
    if isinstance(n, Apply):
        return (n.fn, *n.args)
    if isinstance(n, Restrict):
        return (n.domain, n.body)
    if isinstance(n, Feedback):
        return (n.init, n.evolve)
    if isinstance(n, Nbr):
        return (n.body,)
    raise InternalError(f"not a graph node: {n!r}")


def rebuild(n: GNode, kids: tuple) -> GNode:
    """``n`` with new children (same span and type)."""
    if isinstance(n, (Const, Ref, Global)):
        return n
    if isinstance(n, Op):
        return dataclasses.replace(n, args=tuple(kids))
    if isinstance(n, Bind):
        return dataclasses.replace(n, value=kids[0], body=kids[1])
    if isinstance(n, Lam):
        return dataclasses.replace(n, body=kids[0])
    if isinstance(n, Apply):
        return dataclasses.replace(n, fn=kids[0], args=tuple(kids[1:]))
    if isinstance(n, Restrict):
        return dataclasses.replace(n, domain=kids[0], body=kids[1])
    if isinstance(n, Feedback):
        return dataclasses.replace(n, init=kids[0], evolve=kids[1])
    if isinstance(n, Nbr):
        return dataclasses.replace(n, body=kids[0])
    raise InternalError(f"not a graph node: {n!r}")


def walk(n: GNode):
    """Every node under ``n`` in pre-order (evaluation order of the parts)."""
    stack = [n]
    while stack:
        x = stack.pop()
        yield x
        stack.extend(reversed(children(x)))


def with_type(n: GNode, t) -> GNode:
    return dataclasses.replace(n, type=t)


# ---------------------------------------------------------------------------
# Building: core language → graph


class _Namer:
    def __init__(self):
        self.count = 0

    def fresh(self, name: str) -> str:
        self.count += 1
        return f"{name.split('#')[0]}#{self.count}"


def build(program: core.Program) -> Graph:
    """The graph of a loaded program (names resolved, binders made unique)."""
    namer = _Namer()
    def_names = {d.name for d in program.defs}
    defs = {}
    for d in program.defs:
        env = {p: namer.fresh(p) for p in d.params}
        body = _Builder(def_names, namer).build(d.body, env, 0)
        defs[d.name] = Lam(tuple(env[p] for p in d.params), body, span=d.span)
    main = _Builder(def_names, namer).build(program.main, {}, 0)
    return Graph(defs, main, program.filename)


class _Builder:
    def __init__(self, defs: set, namer: _Namer):
        self.defs, self.namer = defs, namer

    def build(self, e, env: dict, depth: int) -> GNode:
        s, d1 = e.span, depth + 1
        kw = {"span": s, "depth": depth}
        if isinstance(e, core.Lit):
            return Const(e.value, **kw)
        if isinstance(e, core.Var):
            if e.name in env:
                return Ref(env[e.name], **kw)
            if e.name in self.defs:
                return Global(e.name, **kw)
            raise ProtoNameError(f"unknown name '{e.name}'", s)
        if isinstance(e, core.Prim):
            p = lookup(e.op)
            if p is None:
                raise ProtoNameError(f"unknown primitive '{e.op}'", s)
            return Op(p.name, tuple(self.build(a, env, d1) for a in e.args), **kw)
        if isinstance(e, core.Let):
            return self.let(list(e.bindings), e.body, env, depth, s)
        if isinstance(e, core.Lambda):
            inner = dict(env)
            for p in e.params:
                inner[p] = self.namer.fresh(p)
            # a lambda's body is evaluated at its call site: depths restart
            return Lam(tuple(inner[p] for p in e.params), self.build(e.body, inner, 0), **kw)
        if isinstance(e, core.Call):
            return Apply(self.build(e.fn, env, d1),
                         tuple(self.build(a, env, d1) for a in e.args), **kw)
        if isinstance(e, core.Restrict):
            return Restrict(self.build(e.domain, env, d1), self.build(e.body, env, d1), **kw)
        if isinstance(e, core.Rep):
            inner = dict(env)
            inner[e.var] = self.namer.fresh(e.var)
            return Feedback(inner[e.var], self.build(e.init, env, d1),
                            self.build(e.evolve, inner, d1), **kw)
        if isinstance(e, core.Nbr):
            return Nbr(self.build(e.body, env, d1), **kw)
        raise ProtoFormError(f"not a core form: {type(e).__name__}", s)

    def let(self, bindings, body, env, depth, span) -> GNode:
        # (let* ((a x) (b y)) body): every binding and the body sit one level
        # below the let, as in the core tree. One scope per let form, built
        # in a loop: memory and stack stay linear in the number of bindings.
        inner = dict(env)
        built = []
        for name, value in bindings:
            v = self.build(value, inner, depth + 1)
            inner[name] = self.namer.fresh(name)
            built.append((inner[name], v, getattr(value, "span", span)))
        out = self.build(body, inner, depth + 1)
        for name, v, s in reversed(built):
            out = Bind(name, v, out, span=s, depth=depth)
        return out


# ---------------------------------------------------------------------------
# Pretty-printing


def pretty(g, indent: int = 0) -> str:
    """One node per line, children indented, types after a colon."""
    if isinstance(g, Graph):
        parts = [f"def {name}({', '.join(lam.params)}):\n{pretty(lam.body, 1)}"
                 for name, lam in g.defs.items()]
        parts.append(f"main:\n{pretty(g.main, 1)}")
        return "\n".join(parts)
    pad = "  " * indent
    t = f" : {g.type}" if g.type is not None else ""
    head = _head(g)
    lines = [f"{pad}{head}{t}"]
    for c in children(g):
        lines.append(pretty(c, indent + 1))
    return "\n".join(lines)


def _head(g: GNode) -> str:
    if isinstance(g, Const):
        return f"const {core.to_proto(core.Lit(g.value))}"
    if isinstance(g, Ref):
        return f"ref {g.name}"
    if isinstance(g, Global):
        return f"global {g.name}"
    if isinstance(g, Op):
        return f"op {g.op}"
    if isinstance(g, Bind):
        return f"bind {g.name}"
    if isinstance(g, Lam):
        return f"lambda ({' '.join(g.params)})"
    if isinstance(g, Apply):
        return "apply"
    if isinstance(g, Restrict):
        return "restrict"
    if isinstance(g, Feedback):
        return f"feedback {g.var}"
    if isinstance(g, Nbr):
        return "nbr"
    raise InternalError(f"not a graph node: {g!r}")


# ---------------------------------------------------------------------------
# Checking (run after every pass in tests)


def check(g: Graph, *, inlined: bool = False, typed: bool = False) -> None:
    """Assert the graph's invariants; raise ``InternalError`` on a violation.

    Every ``Ref`` is bound by an enclosing binder, binder names are unique,
    every ``Op`` names a primitive of the table with an accepted arity,
    no ``nbr`` takes a neighbourhood field; with ``inlined`` no ``Apply``/``Global`` remains
    and a ``Lam`` appears only as an argument of a higher-order primitive;
    with ``typed`` every node has a type.
    """
    seen: set = set()
    for lam in g.defs.values():
        _check(lam, set(), seen, False, inlined, typed, lam_ok=True)
    _check(g.main, set(), seen, False, inlined, typed, lam_ok=False)


def _fail(msg: str, n: GNode):
    raise InternalError(f"graph check: {msg} at {n.span}: {_head(n)}")


def _bind(name, n, seen):
    if name in seen:
        _fail(f"binder {name} bound twice", n)
    seen.add(name)


def _check(n, scope, seen, in_nbr, inlined, typed, lam_ok):
    if not isinstance(n, GNode):
        raise InternalError(f"graph check: not a node: {n!r}")
    if typed and n.type is None:
        _fail("untyped node", n)
    if isinstance(n, Ref) and n.name not in scope:
        _fail(f"unbound reference {n.name}", n)
    if isinstance(n, Global) and inlined:
        _fail("global reference after inlining", n)
    if isinstance(n, Apply) and inlined:
        _fail("application after inlining", n)
    if isinstance(n, Lam) and inlined and not lam_ok:
        _fail("lambda outside a higher-order primitive after inlining", n)
    # nbr over a local computed with nbr is fine (each inner nbr is its own
    # export); an nbr of a neighbourhood field is not
    if isinstance(n, Nbr) and (isinstance(n.body, Nbr) or (
            typed and type(n.body.type).__name__ == "FieldT")):
        _fail("nested nbr (nbr of a neighbourhood field)", n)
    if isinstance(n, Op):
        p = lookup(n.op)
        if p is None or p.name != n.op:
            _fail(f"unknown primitive {n.op}", n)
        if not p.accepts(len(n.args)):
            _fail(f"arity {len(n.args)} for {n.op}", n)
    kids = children(n)
    inner = scope
    if isinstance(n, Bind):
        _check(n.value, scope, seen, in_nbr, inlined, typed, False)
        _bind(n.name, n, seen)
        _check(n.body, scope | {n.name}, seen, in_nbr, inlined, typed, False)
        return
    if isinstance(n, Lam):
        for p in n.params:
            _bind(p, n, seen)
        inner = scope | set(n.params)
    if isinstance(n, Feedback):
        _check(n.init, scope, seen, in_nbr, inlined, typed, False)
        _bind(n.var, n, seen)
        _check(n.evolve, scope | {n.var}, seen, in_nbr, inlined, typed, False)
        return
    higher = isinstance(n, Op) and lookup(n.op).kind == "higher"
    for c in kids:
        _check(c, inner, seen, in_nbr or isinstance(n, Nbr), inlined, typed, higher)
