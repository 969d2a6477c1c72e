"""The core language: what every surface form of Proto reduces to.

Both the reference interpreter (``semantics/``) and the compiler
(``compiler/``) start from these nodes; neither parses text itself.

The core has nine expression forms, one per concept of the paper's four
families of primitives (Sect. 3.2) plus binding:

===========  ==============================================================
``Lit``      a constant: a float (booleans are 1.0/0.0), a ``Symbol``, or a
             tuple of constants
``Var``      a reference to a ``Let``/``Lambda``/``Rep`` binding
``Prim``     application of a primitive of the one table
             (``primitives.py``): pointwise, sensor, actuator, neighbourhood
             measure or summary, tuple operations, ``mux``
``Let``      non-recursive binding of names to values, in order
``Lambda``   an anonymous function (only ever applied, never stored on a
             device: the compiler inlines)
``Call``     application of a ``Lambda`` or of a top-level ``Def`` (by name)
``Restrict`` evaluate ``body`` only on the points where ``domain`` is true
``Rep``      feedback: ``var`` holds the value ``evolve`` had at this point's
             previous evaluation (``init`` where the point was not in the
             domain then); the value is the current ``evolve``
``Nbr``      the neighbourhood field of ``body``'s values (not nested)
===========  ==============================================================

``if`` is ``Let`` + ``Mux`` of two ``Restrict``s; ``letfed`` with several
variables or tuple patterns is one ``Rep`` over a tuple; ``delay`` is a
``Rep`` over a pair. Spans are carried on every node but ignored by
equality, so "print then read then expand is the identity" can be tested.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Union

from .errors import NO_SPAN, Span


@dataclass(frozen=True)
class Symbol:
    """A quoted name such as ``'stop``; compared by identity (its name)."""

    name: str

    def __str__(self) -> str:
        return f"'{self.name}"


Constant = Union[float, Symbol, tuple]


@dataclass(frozen=True)
class Node:
    span: Span = field(default=NO_SPAN, compare=False, repr=False, kw_only=True)


@dataclass(frozen=True)
class Lit(Node):
    value: Constant


@dataclass(frozen=True)
class Var(Node):
    name: str


@dataclass(frozen=True)
class Prim(Node):
    """A primitive of the table, by canonical name (aliases are resolved)."""

    op: str
    args: tuple = ()


@dataclass(frozen=True)
class Let(Node):
    """``bindings`` is a tuple of (name, expr); each sees the ones before."""

    bindings: tuple
    body: "Expr"


@dataclass(frozen=True)
class Lambda(Node):
    params: tuple  # of str
    body: "Expr"


@dataclass(frozen=True)
class Call(Node):
    """``fn`` is a ``Lambda``, a ``Var`` bound to one, or ``Var`` of a ``Def``."""

    fn: "Expr"
    args: tuple = ()


@dataclass(frozen=True)
class Restrict(Node):
    domain: "Expr"
    body: "Expr"


@dataclass(frozen=True)
class Rep(Node):
    var: str
    init: "Expr"
    evolve: "Expr"


@dataclass(frozen=True)
class Nbr(Node):
    body: "Expr"


Expr = Union[Lit, Var, Prim, Let, Lambda, Call, Restrict, Rep, Nbr]


@dataclass(frozen=True)
class Def(Node):
    """A named top-level function: ``(def name (params...) body)``."""

    name: str
    params: tuple
    body: Expr


@dataclass(frozen=True)
class Program(Node):
    """A loaded program: its definitions (own and library) and main expression.

    ``defs`` maps name → ``Def`` for every function the program can reach,
    in dependency order; ``main`` is the last non-definition form.
    """

    defs: tuple  # of Def
    main: Expr
    filename: str = field(default="<expr>", compare=False)

    def lookup(self, name: str) -> Def | None:
        for d in self.defs:
            if d.name == name:
                return d
        return None


# ---------------------------------------------------------------------------
# Printing: core → Proto text that reads and expands back to the same core.

def _const(v: Constant) -> str:
    if isinstance(v, Symbol):
        return f"'{v.name}"
    if isinstance(v, tuple):
        return "(tup" + "".join(" " + _const(x) for x in v) + ")"
    f = float(v)
    if f != f:
        return "nan"
    if f == float("inf"):
        return "inf"
    if f == float("-inf"):
        return "-inf"
    if f.is_integer() and abs(f) < 1e15:
        return str(int(f))
    return repr(f)


def to_proto(e) -> str:
    """Print a core node (or Program) as Proto surface text."""
    if isinstance(e, Program):
        parts = [to_proto(d) for d in e.defs]
        parts.append(to_proto(e.main))
        return "\n".join(parts)
    if isinstance(e, Def):
        return f"(def {e.name} ({' '.join(e.params)}) {to_proto(e.body)})"
    if isinstance(e, Lit):
        return _const(e.value)
    if isinstance(e, Var):
        return e.name
    if isinstance(e, Prim):
        return "(" + " ".join([e.op, *(to_proto(a) for a in e.args)]) + ")"
    if isinstance(e, Let):
        bs = " ".join(f"({n} {to_proto(x)})" for n, x in e.bindings)
        return f"(let* ({bs}) {to_proto(e.body)})"
    if isinstance(e, Lambda):
        return f"(fun ({' '.join(e.params)}) {to_proto(e.body)})"
    if isinstance(e, Call):
        return "(" + " ".join([to_proto(e.fn), *(to_proto(a) for a in e.args)]) + ")"
    if isinstance(e, Restrict):
        return f"(restrict {to_proto(e.domain)} {to_proto(e.body)})"
    if isinstance(e, Rep):
        return f"(rep {e.var} {to_proto(e.init)} {to_proto(e.evolve)})"
    if isinstance(e, Nbr):
        return f"(nbr {to_proto(e.body)})"
    raise TypeError(f"not a core node: {e!r}")


def pretty(e, width: int = 78, indent: int = 0) -> str:
    """Indented printing for ``proto-ref parse``: one line if it fits."""
    flat = to_proto(e)
    if len(flat) + indent <= width or isinstance(e, (Lit, Var)):
        return flat
    pad = " " * (indent + 2)
    if isinstance(e, Program):
        return "\n\n".join([pretty(d, width) for d in e.defs] + [pretty(e.main, width)])
    if isinstance(e, Def):
        head = f"(def {e.name} ({' '.join(e.params)})"
        return f"{head}\n{pad}{pretty(e.body, width, indent + 2)})"
    if isinstance(e, Let):
        bs = ("\n" + pad + "      ").join(
            f"({n} {pretty(x, width, indent + 8 + len(n))})" for n, x in e.bindings)
        return f"(let* ({bs})\n{pad}{pretty(e.body, width, indent + 2)})"
    if isinstance(e, Lambda):
        return f"(fun ({' '.join(e.params)})\n{pad}{pretty(e.body, width, indent + 2)})"
    if isinstance(e, Rep):
        return (f"(rep {e.var}\n{pad}{pretty(e.init, width, indent + 2)}\n"
                f"{pad}{pretty(e.evolve, width, indent + 2)})")
    if isinstance(e, Restrict):
        return (f"(restrict {pretty(e.domain, width, indent + 10)}\n"
                f"{pad}{pretty(e.body, width, indent + 2)})")
    if isinstance(e, Nbr):
        return f"(nbr {pretty(e.body, width, indent + 5)})"
    if isinstance(e, (Prim, Call)):
        head = e.op if isinstance(e, Prim) else to_proto(e.fn)
        args = [pretty(a, width, indent + 2) for a in e.args]
        return "(" + head + "".join("\n" + pad + a for a in args) + ")"
    raise TypeError(f"not a core node: {e!r}")


def children(e) -> tuple:
    """The direct sub-expressions of a core node, in evaluation order."""
    if isinstance(e, (Lit, Var)):
        return ()
    if isinstance(e, (Prim, )):
        return tuple(e.args)
    if isinstance(e, Let):
        return tuple(x for _, x in e.bindings) + (e.body,)
    if isinstance(e, Lambda):
        return (e.body,)
    if isinstance(e, Call):
        return (e.fn, *e.args)
    if isinstance(e, Restrict):
        return (e.domain, e.body)
    if isinstance(e, Rep):
        return (e.init, e.evolve)
    if isinstance(e, Nbr):
        return (e.body,)
    if isinstance(e, Def):
        return (e.body,)
    raise TypeError(f"not a core node: {e!r}")


def walk(e):
    """Every node under ``e`` (pre-order), ``e`` included."""
    stack = [e]
    while stack:
        n = stack.pop()
        yield n
        stack.extend(reversed(children(n)))
