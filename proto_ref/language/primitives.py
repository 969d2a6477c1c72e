"""THE table of Proto primitives.

One ``Primitive`` record per primitive: canonical name, aliases, arity, type
signature, family, kind, whether it respects the continuous abstraction, a
one-line doc, and (for the kinds that compute pointwise) an implementation
over numpy values (see ``proto_ref.runtime`` for the value representation).
The expander, type inference, the interpreter, constant folding, the emitter
and ``docs/language.md`` all read this table; none keeps a private list.

Signature mini-language (parsed by ``parse_signature``)::

    signature := params "->" type
    params    := "" | type ("," type)* [ "..." ]    ; "..." repeats the last
    type      := "scalar" | "bool" | "symbol" | "vector" | "number"
               | "tuple" | "any" | "fn" | "field[" type "]" | VAR
    VAR       := a single capital letter (a type variable, e.g. T)

``number`` is a scalar or a vector; ``vector`` a tuple of scalars.
Length-dependent results (``+`` of vectors, ``tup``) are refined by the
compiler's per-primitive rules; the signature gives the shape class.

Families follow the paper's Fig. 7: ``pointwise``, ``restriction``,
``feedback``, ``neighbourhood``. Kinds say how an evaluator calls it:

============== ============================================================
``pointwise``  ``impl(*values) -> value`` on rows (points or edges)
``sensor``     read from the environment; no impl (``env.sense(name)``)
``actuator``   written to the environment; value is the argument
``measure``    a neighbourhood field made from the medium (nbr-range ...)
``summary``    ``impl(field_values, hood, valid) -> value over points``
``higher``     takes a function argument (fold, map, fold-hood)
``time``       ``dt`` and friends, supplied by the driver
============== ============================================================
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

FAMILIES = ("pointwise", "restriction", "feedback", "neighbourhood")
KINDS = ("pointwise", "sensor", "actuator", "measure", "summary", "higher", "time")


@dataclass(frozen=True)
class Primitive:
    name: str
    min_args: int
    max_args: Optional[int]         # None: variadic
    signature: str
    family: str
    kind: str
    doc: str
    aliases: tuple = ()
    continuous: bool = True         # False: depends on device count/identity
    impl: Optional[Callable] = field(default=None, compare=False)
    null: Optional[object] = None   # actuators: the value when not driven

    def accepts(self, n: int) -> bool:
        return n >= self.min_args and (self.max_args is None or n <= self.max_args)

    def arity_text(self) -> str:
        if self.max_args is None:
            return f"at least {self.min_args}"
        if self.min_args == self.max_args:
            return str(self.min_args)
        return f"{self.min_args} to {self.max_args}"


TABLE: dict[str, Primitive] = {}
_BY_ALIAS: dict[str, str] = {}


def register(p: Primitive) -> Primitive:
    assert p.family in FAMILIES, p
    assert p.kind in KINDS, p
    for n in (p.name, *p.aliases):
        assert n not in _BY_ALIAS, f"duplicate primitive name {n}"
        _BY_ALIAS[n] = p.name
    TABLE[p.name] = p
    return p


def lookup(name: str) -> Primitive | None:
    """The primitive a name (canonical or alias) denotes, or None."""
    canon = _BY_ALIAS.get(name)
    return TABLE[canon] if canon is not None else None


def all_names() -> list[str]:
    return sorted(_BY_ALIAS)
