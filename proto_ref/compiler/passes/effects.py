"""What a sub-graph does besides computing its value.

An *effect* here is anything that removing or reordering the sub-graph
would change: driving an actuator, or drawing from the random generator
(the reference draws in evaluation order, so a dropped draw shifts every
later one). Feedback and ``nbr`` are not effects for this purpose: a
feedback or export whose value nobody uses is unobservable.
"""

from __future__ import annotations

from ...language.primitives import lookup
from .. import graph as G

EFFECT_KINDS = ("actuator", "random")


def has_effect(n: G.GNode) -> bool:
    for x in G.walk(n):
        if isinstance(x, G.Op) and lookup(x.op).kind in EFFECT_KINDS:
            return True
    return False


def is_stateful(n: G.GNode) -> bool:
    """Whether ``n`` contains feedback, an export, a measure or an effect
    (the parts whose result depends on the restriction domain, not only on
    values: a measure sees only the neighbours in the same domain)."""
    for x in G.walk(n):
        if isinstance(x, (G.Feedback, G.Nbr)):
            return True
        if isinstance(x, G.Op) and lookup(x.op).kind in EFFECT_KINDS + ("measure",):
            return True
    return False


def uses(n: G.GNode, name: str) -> bool:
    return any(isinstance(x, G.Ref) and x.name == name for x in G.walk(n))


# Pointwise primitives that fault only on shapes (never on values), so with
# scalar arguments they never fault: numpy gives inf/nan where C would trap.
_VALUE_FAULTS = {"elt", "slice", "1st", "2nd", "3rd"}


def may_fault(n: G.GNode) -> bool:
    """Whether evaluating ``n`` may raise a run-time error (a type fault of a
    primitive). The reference evaluates every binding and every part of an
    ``all``, so a part that may fault must be kept even when its value is not
    used: dropping it would turn an error into a value on one engine only.
    Safe: constants, variables, tuples of safe parts, and pointwise
    primitives applied to safe scalar arguments."""
    from .. import types as T

    for x in G.walk(n):
        if isinstance(x, (G.Const, G.Ref, G.Nbr)):   # (nbr's body is walked too)
            continue
        if not isinstance(x, G.Op):
            return True
        p = lookup(x.op)
        if x.op == "tup":
            continue
        if p.kind != "pointwise" or x.op in _VALUE_FAULTS:
            return True
        if not all(isinstance(a.type, (T.Scalar, T.Bool, T.Sym)) for a in x.args):
            return True
    return False
