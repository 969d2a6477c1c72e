"""Inlining of ``def``s and lambdas: every application is replaced by a copy
of the function's body with its parameters bound to the arguments.

Every call is expanded because a script has no call stack for state: each
call site of a function with ``rep`` or ``nbr`` inside needs its own state
and export slots (the reference keys them by call path the same way). So
this part runs with or without optimisation. Arguments are bound in order
(``Bind``), which keeps the evaluation order — and so the order of random
draws — of the reference. A function-valued argument or binding is
substituted, not bound: functions are compile-time values.

With ``propagate=True`` (optimisation on) bindings of a constant or of
another variable are also substituted into their uses.
"""

from __future__ import annotations

import dataclasses

from ...language.errors import ProtoArityError, ProtoFormError, ProtoTypeError
from .. import graph as G


# The largest program the inliner builds, in graph nodes. Every call is
# expanded, so a chain of defs that each call the previous one twice grows
# exponentially: a few hundred bytes of source could otherwise ask for
# millions of nodes (and minutes). The bundled programs inline to a few
# hundred nodes at most.
MAX_INLINED_NODES = 100_000


class _Fresh:
    def __init__(self):
        self.count = 0
        self.nodes = 0

    def __call__(self, name: str) -> str:
        self.count += 1
        return f"{name.split('#')[0]}#i{self.count}"


def inline(g: G.Graph, *, propagate: bool = False) -> G.Graph:
    """The graph with every application expanded; ``defs`` become empty."""
    inl = _Inliner(g.defs, _Fresh())
    main = inl.run(g.main, {}, ())
    if not propagate:
        return G.Graph({}, main, g.filename)
    return G.Graph({}, propagate_values(main), g.filename)


def shift(n: G.GNode, k: int) -> G.GNode:
    """``n`` with every depth increased by ``k`` (a body moved under a call)."""
    kids = tuple(shift(c, k) for c in G.children(n))
    return dataclasses.replace(G.rebuild(n, kids), depth=n.depth + k)


def rename(n: G.GNode, fresh, mapping: dict | None = None) -> G.GNode:
    """A copy of ``n`` whose binders (and their references) have fresh names.

    Binder names are unique in the graph, so one mapping serves the whole
    copy (no copy per scope: memory stays linear in the number of binders).
    """
    return _rename(n, fresh, dict(mapping or {}))


def _rename(n: G.GNode, fresh, m: dict) -> G.GNode:
    fresh.nodes += 1
    if isinstance(n, G.Ref):
        return dataclasses.replace(n, name=m.get(n.name, n.name))
    if isinstance(n, G.Bind):
        v = _rename(n.value, fresh, m)
        m[n.name] = fresh(n.name)
        return dataclasses.replace(n, name=m[n.name], value=v, body=_rename(n.body, fresh, m))
    if isinstance(n, G.Feedback):
        init = _rename(n.init, fresh, m)
        m[n.var] = fresh(n.var)
        return dataclasses.replace(n, var=m[n.var], init=init, evolve=_rename(n.evolve, fresh, m))
    if isinstance(n, G.Lam):
        for p in n.params:
            m[p] = fresh(p)
        return dataclasses.replace(n, params=tuple(m[p] for p in n.params),
                                   body=_rename(n.body, fresh, m))
    return G.rebuild(n, tuple(_rename(c, fresh, m) for c in G.children(n)))


class _Inliner:
    def __init__(self, defs: dict, fresh):
        self.defs, self.fresh = defs, fresh

    def run(self, n: G.GNode, fns: dict, stack: tuple) -> G.GNode:
        """Inline under ``n``; ``fns`` maps names bound to functions → ``Lam``."""
        if isinstance(n, G.Apply):
            return self.apply(n, fns, stack)
        if isinstance(n, (G.Ref, G.Global)):
            fn = self.function(n, fns, stack)
            if fn is not None:
                lam, stack2 = fn
                lam = rename(lam, self.fresh)
                self.budget(n)
                return self.run(lam, fns, stack2)
            return n
        if isinstance(n, G.Bind):
            fn = self.function_value(n.value, fns, stack)
            if fn is not None:  # a compile-time function: substitute, drop the binding
                return self.run(n.body, {**fns, n.name: fn}, stack)
            return dataclasses.replace(n, value=self.run(n.value, fns, stack),
                                       body=self.run(n.body, fns, stack))
        return G.rebuild(n, tuple(self.run(c, fns, stack) for c in G.children(n)))

    def budget(self, n: G.GNode) -> None:
        """Stop, at the call that crosses it, once inlining has copied more
        than ``MAX_INLINED_NODES`` nodes."""
        if self.fresh.nodes > MAX_INLINED_NODES:
            name = n.fn.name if isinstance(n, G.Apply) and isinstance(
                n.fn, (G.Global, G.Ref)) else getattr(n, "name", "a function")
            raise ProtoFormError(
                f"the program is too large once every call is inlined: more than "
                f"{MAX_INLINED_NODES:,} graph nodes by this call of {name}", n.span,
                hint="every call of a def is expanded in place; a def that calls another "
                     "several times multiplies its size (pass a shared value with let)")

    def function_value(self, n, fns, stack):
        if isinstance(n, G.Lam):
            return (n, stack)
        if isinstance(n, (G.Ref, G.Global)):
            return self.function(n, fns, stack)
        return None

    def function(self, n, fns, stack):
        """(Lam, call stack) that ``n`` denotes, or None for a data value."""
        if isinstance(n, G.Ref):
            return fns.get(n.name)
        if isinstance(n, G.Global):
            if n.name in stack:
                chain = " -> ".join((*stack[stack.index(n.name):], n.name))
                raise ProtoFormError(
                    f"recursive definition {n.name} ({chain}): the compiler inlines every "
                    "call, so recursion is not allowed", n.span)
            return (self.defs[n.name], stack + (n.name,))
        return None

    def apply(self, n: G.Apply, fns: dict, stack: tuple) -> G.GNode:
        fn = self.function_value(n.fn, fns, stack)
        if fn is None:
            raise ProtoTypeError("cannot call this value: expected a function", n.fn.span)
        lam, inner_stack = fn
        if len(lam.params) != len(n.args):
            name = n.fn.name if isinstance(n.fn, (G.Global, G.Ref)) else "this function"
            raise ProtoArityError(f"{name} takes {len(lam.params)} argument(s), given "
                                  f"{len(n.args)}", n.span)
        lam = rename(lam, self.fresh)
        self.budget(n)
        body = shift(lam.body, n.depth + 1)
        inner_fns = dict(fns)
        binds = []
        for p, a in zip(lam.params, n.args):
            afn = self.function_value(a, fns, stack)
            if afn is not None:
                inner_fns[p] = afn
            else:
                binds.append((p, self.run(a, fns, stack), a))
        out = self.run(body, inner_fns, inner_stack)
        for p, value, a in reversed(binds):
            out = G.Bind(p, value, out, span=a.span, depth=n.depth)
        return out


def propagate_values(n: G.GNode, subst: dict | None = None) -> G.GNode:
    """Substitute bindings of constants and variables into their uses."""
    # binder names are unique: one substitution serves the whole graph
    return _propagate(n, dict(subst or {}))


def _propagate(n: G.GNode, subst: dict) -> G.GNode:
    if isinstance(n, G.Ref):
        got = subst.get(n.name)
        return dataclasses.replace(got, span=n.span, depth=n.depth) if got is not None else n
    if isinstance(n, G.Bind):
        v = _propagate(n.value, subst)
        if isinstance(v, (G.Const, G.Ref)):
            subst[n.name] = v
            return _propagate(n.body, subst)
        return dataclasses.replace(n, value=v, body=_propagate(n.body, subst))
    return G.rebuild(n, tuple(_propagate(c, subst) for c in G.children(n)))
