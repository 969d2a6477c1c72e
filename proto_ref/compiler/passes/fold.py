"""Constant folding: a pointwise primitive applied to constants becomes the
constant it computes, using the table's own implementation on one-row
arrays (so a folded value is bit for bit what the VM would compute).

Also folds the choices that constants decide: ``(mux c a b)`` with a
constant test keeps the chosen branch when the other has no effect
(actuator or random draw), and ``(restrict true body)`` is ``body``.
"""

from __future__ import annotations

import numpy as np

from ...language.core import Symbol
from ...language.primitives import lookup
from ...runtime import symbol_code, symbol_name
from .. import graph as G
from .. import types as T
from .effects import has_effect


def fold(g: G.Graph) -> G.Graph:
    return g.replace_main(fold_node(g.main))


def fold_node(n: G.GNode) -> G.GNode:
    n = G.rebuild(n, tuple(fold_node(c) for c in G.children(n)))
    if isinstance(n, G.Op):
        return _fold_op(n)
    if isinstance(n, G.Restrict) and _truth(n.domain) is True:
        return n.body
    return n


def _fold_op(n: G.Op) -> G.GNode:
    p = lookup(n.op)
    if p.kind != "pointwise" or p.impl is None:
        return n
    if n.op == "mux" and len(n.args) == 3:
        t = _truth(n.args[0])
        if t is not None:
            keep, drop = (n.args[1], n.args[2]) if t else (n.args[2], n.args[1])
            if _may_drop(drop) and not has_effect(n.args[0]) and _same_shape(keep, drop):
                return keep
    if not all(isinstance(a, G.Const) for a in n.args):
        return n
    try:
        with np.errstate(all="ignore"):
            out = p.impl(*(runtime_constant(a.value) for a in n.args))
        value = to_constant(out)
    except Exception:  # noqa: BLE001 - a fault is left for run time to report
        return n
    if value is None:
        return n
    return G.Const(value, span=n.span, type=n.type, depth=n.depth)


def _may_drop(n: G.GNode) -> bool:
    """Whether the branch a constant test rejects can go without changing
    what the program does: no effect, and nothing in it that the reference
    evaluates on a non-empty domain (where a type fault would be raised).
    That is a constant, a variable, or a restriction to a constant-false
    domain (the untaken branch of an ``if``)."""
    if isinstance(n, (G.Const, G.Ref)):
        return True
    return (isinstance(n, G.Restrict) and _truth(n.domain) is False
            and not has_effect(n.body))


def shape(t):
    """The shape ``mux`` sees in a value of type ``t`` (None: not static).

    A scalar, boolean or symbol is one float; a tuple its elements' shapes;
    a field is marked as one (a local branch would drop the lifting)."""
    if isinstance(t, T.FieldT):
        inner = shape(t.elem)
        return None if inner is None else ("field", inner)
    if isinstance(t, (T.Scalar, T.Bool, T.Sym)):
        return "s"
    if isinstance(t, T.Tup) and t.elems is not None:
        parts = tuple(shape(e) for e in t.elems)
        return None if any(p is None for p in parts) else ("tup", parts)
    return None


def _same_shape(a: G.GNode, b: G.GNode) -> bool:
    """Whether choosing ``a`` alone gives what ``mux`` would: ``mux`` pads
    the shorter tuple with zeros, so the branches must have one shape."""
    sa = shape(a.type)
    return sa is not None and sa == shape(b.type)


def _truth(n: G.GNode):
    if isinstance(n, G.Const) and isinstance(n.value, float):
        return n.value != 0.0
    return None


def runtime_constant(c):
    """A constant as a one-row runtime value."""
    if isinstance(c, tuple):
        return tuple(runtime_constant(x) for x in c)
    if isinstance(c, Symbol):
        return np.full(1, symbol_code(c.name))
    return np.full(1, float(c))


def to_constant(v):
    """A one-row runtime value back as a constant (None if it is not one)."""
    if isinstance(v, tuple):
        out = tuple(to_constant(x) for x in v)
        return None if any(x is None for x in out) else out
    a = np.asarray(v, dtype=float)
    if a.shape not in ((1,), ()):
        return None
    f = float(a.reshape(-1)[0]) if a.size else None
    if f is None:
        return None
    name = symbol_name(f)
    return Symbol(name) if name is not None else f
