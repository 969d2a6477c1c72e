"""Removal of dead and empty structure.

* a binding nobody reads, whose value has no effect and cannot fault, is
  dropped (the reference evaluates it: a fault there is the program's);
* a restriction whose body neither keeps state, exports nor acts is the
  body itself: a pure computation gives the same value on the domain
  whatever the domain is (the reference computes every row too) — unless
  it may fault: a value-dependent fault (an ``elt`` index that differs
  between devices) may come only from rows outside the domain;
* ``(all a ... z)`` keeps only the parts with effects or that may fault,
  and ``z``.
"""

from __future__ import annotations

import dataclasses

from .. import graph as G
from .effects import has_effect, is_stateful, may_fault, uses


def prune(g: G.Graph) -> G.Graph:
    return g.replace_main(prune_node(g.main))


def prune_node(n: G.GNode) -> G.GNode:
    n = G.rebuild(n, tuple(prune_node(c) for c in G.children(n)))
    if isinstance(n, G.Bind) and not uses(n.body, n.name) and not has_effect(n.value) \
            and not may_fault(n.value):
        return n.body
    if isinstance(n, G.Restrict) and not is_stateful(n.body) and not has_effect(n.domain) \
            and not may_fault(n.body):
        return n.body
    if isinstance(n, G.Op) and n.op == "all" and len(n.args) > 1:
        kept = tuple(a for a in n.args[:-1] if has_effect(a) or may_fault(a)) + (n.args[-1],)
        if len(kept) == 1:
            return kept[0]
        return dataclasses.replace(n, args=kept)
    return n
