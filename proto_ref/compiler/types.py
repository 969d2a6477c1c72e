"""Type inference over the dataflow graph.

Types: ``scalar``, ``bool`` (a scalar), ``symbol``, tuples with their
element types (a tuple of scalars prints as ``(vector n)``; a length not
known statically is ``?``), ``fn`` (a lambda; only as an argument of a
higher-order primitive), ``(field T)`` (a neighbourhood value) and ``any``
(nothing known: accepted everywhere, never an error).

Inference is driven by the signatures of the one primitive table
(``language/primitives.py``), plus per-primitive refinement rules keyed by
name (``RULES``) for results whose shape depends on the arguments (the
length of ``(+ v w)``, the element ``(elt t 2)`` picks, ...). Pointwise
primitives lift over fields: a field argument makes the result a field.
Inference runs after inlining, so each call of a ``def`` is typed at its own
argument types.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass
from typing import Callable

from ..language.errors import InternalError, ProtoTypeError
from ..language.expand import field_test_error, nbr_of_field_error
from ..language.primitives import lookup, parse_signature
from . import graph as G

# ---------------------------------------------------------------------------
# Types


@dataclass(frozen=True)
class Type:
    def __str__(self) -> str:  # pragma: no cover - every subclass overrides
        return "type"


@dataclass(frozen=True)
class Scalar(Type):
    def __str__(self):
        return "scalar"


@dataclass(frozen=True)
class Bool(Type):
    def __str__(self):
        return "bool"


@dataclass(frozen=True)
class Sym(Type):
    def __str__(self):
        return "symbol"


@dataclass(frozen=True)
class Tup(Type):
    """A tuple: ``elems`` when the length is known, else ``elem`` repeated."""

    elems: tuple | None = None
    elem: Type | None = None

    @property
    def length(self) -> int | None:
        return None if self.elems is None else len(self.elems)

    def is_vector(self) -> bool:
        if self.elems is None:
            return isinstance(self.elem, (Scalar, Bool))
        return all(isinstance(e, (Scalar, Bool)) for e in self.elems)

    def element(self, i: int | None) -> Type:
        if self.elems is None:
            return self.elem or ANY
        if i is None:
            return join_all(self.elems) if self.elems else ANY
        return self.elems[i] if 0 <= i < len(self.elems) else ANY

    def __str__(self):
        if self.elems is None:
            if isinstance(self.elem, Scalar):
                return "(vector ?)"
            return f"(tuple {self.elem or ANY} ...)"
        if self.elems and self.is_vector():
            return f"(vector {len(self.elems)})"
        if not self.elems:
            return "(tuple)"
        return "(tuple " + " ".join(str(e) for e in self.elems) + ")"


@dataclass(frozen=True)
class Fn(Type):
    arity: int | None = None

    def __str__(self):
        return "fn" if self.arity is None else f"(fn {self.arity})"


@dataclass(frozen=True)
class FieldT(Type):
    elem: Type

    def __str__(self):
        return f"(field {self.elem})"


@dataclass(frozen=True)
class AnyT(Type):
    def __str__(self):
        return "any"


SCALAR, BOOL, SYMBOL, ANY = Scalar(), Bool(), Sym(), AnyT()
VECTOR = Tup(None, SCALAR)
TUPLE = Tup(None, ANY)


def vector(n: int | None) -> Tup:
    return VECTOR if n is None else Tup((SCALAR,) * n)


def const_type(v) -> Type:
    from ..language.core import Symbol

    if isinstance(v, Symbol):
        return SYMBOL
    if isinstance(v, tuple):
        return Tup(tuple(const_type(x) for x in v))
    if isinstance(v, bool):
        return BOOL
    return SCALAR


def local(t: Type) -> Type:
    return t.elem if isinstance(t, FieldT) else t


def is_field(t: Type) -> bool:
    return isinstance(t, FieldT)


def fully_known(t: Type) -> bool:
    """Whether a value of ``t`` has a statically known structure."""
    if isinstance(t, (AnyT, Fn)):
        return False
    if isinstance(t, FieldT):
        return fully_known(t.elem)
    if isinstance(t, Tup):
        return t.elems is not None and all(fully_known(e) for e in t.elems)
    return True


# ---------------------------------------------------------------------------
# Join (least upper bound) and matching


def join(a: Type, b: Type) -> Type:
    """The type of a value that may be an ``a`` or a ``b`` (mux, rep)."""
    if a == b:
        return a
    if isinstance(a, AnyT) or isinstance(b, AnyT):
        return ANY
    if isinstance(a, FieldT) or isinstance(b, FieldT):
        return FieldT(join(local(a), local(b)))
    if _scalarish(a) and _scalarish(b):
        return SCALAR
    if isinstance(a, Tup) and isinstance(b, Tup):
        if a.elems is not None and b.elems is not None and len(a.elems) == len(b.elems):
            return Tup(tuple(join(x, y) for x, y in zip(a.elems, b.elems)))
        return Tup(None, join(a.element(None), b.element(None)))
    if isinstance(a, Fn) and isinstance(b, Fn):
        return Fn()
    return ANY


def join_all(ts) -> Type:
    ts = list(ts)
    out = ts[0] if ts else ANY
    for t in ts[1:]:
        out = join(out, t)
    return out


def _scalarish(t: Type) -> bool:
    return isinstance(t, (Scalar, Bool, Sym))


def incompatible(a: Type, b: Type) -> bool:
    """Whether a value may not be both an ``a`` and a ``b`` (shape clash)."""
    a, b = local(a), local(b)
    if isinstance(a, AnyT) or isinstance(b, AnyT):
        return False
    if _scalarish(a) != _scalarish(b):
        return True
    if isinstance(a, Tup) and isinstance(b, Tup):
        if a.elems is not None and b.elems is not None:
            if len(a.elems) != len(b.elems):
                return True
            return any(incompatible(x, y) for x, y in zip(a.elems, b.elems))
    return isinstance(a, Fn) != isinstance(b, Fn)


# ---------------------------------------------------------------------------
# Signatures of the table


def param_pattern(sig, i: int) -> str:
    if i < len(sig.params):
        return sig.params[i]
    if sig.variadic and sig.params:
        return sig.params[-1]
    return "any"


_ARTICLE = {"scalar": "a scalar", "bool": "a boolean", "symbol": "a symbol",
            "vector": "a vector", "number": "a number (scalar or vector)",
            "tuple": "a tuple", "fn": "a function", "any": "a value"}


def describe(pattern: str) -> str:
    m = re.fullmatch(r"field\[(.*)\]", pattern)
    if m:
        inner = describe(m.group(1))
        return "a field" if inner == "a value" else f"a field of {inner.split(' ', 1)[1]}s"
    return _ARTICLE.get(pattern, "a value")


def matches(pattern: str, t: Type, tvars: dict) -> bool:
    """Whether local type ``t`` fits ``pattern`` (binding type variables)."""
    if isinstance(t, AnyT):
        return True
    m = re.fullmatch(r"field\[(.*)\]", pattern)
    if m:
        return isinstance(t, FieldT) and matches(m.group(1), t.elem, tvars)
    if isinstance(t, FieldT):
        return False
    if re.fullmatch(r"[A-Z]", pattern):
        if pattern in tvars:
            tvars[pattern] = join(tvars[pattern], t)
        else:
            tvars[pattern] = t
        return True
    if pattern == "any":
        return not isinstance(t, Fn)
    if pattern in ("scalar", "bool", "symbol"):
        return _scalarish(t)
    if pattern == "fn":
        return isinstance(t, Fn)
    if pattern == "number":
        return _scalarish(t) or (isinstance(t, Tup) and _vectorish(t))
    if pattern == "vector":
        return isinstance(t, Tup) and _vectorish(t)
    if pattern == "tuple":
        return isinstance(t, Tup)
    return True  # an unknown pattern word: accept rather than reject good programs


def _vectorish(t: Tup) -> bool:
    if t.elems is None:
        return not isinstance(t.elem, (Tup, Fn))
    return all(not isinstance(e, (Tup, Fn, FieldT)) for e in t.elems)


def result_type(pattern: str, tvars: dict) -> Type:
    m = re.fullmatch(r"field\[(.*)\]", pattern)
    if m:
        return FieldT(result_type(m.group(1), tvars))
    if re.fullmatch(r"[A-Z]", pattern):
        return tvars.get(pattern, ANY)
    return {"scalar": SCALAR, "bool": BOOL, "symbol": SYMBOL, "vector": VECTOR,
            "number": ANY, "tuple": TUPLE, "fn": Fn(), "any": ANY}.get(pattern, ANY)


# ---------------------------------------------------------------------------
# Refinement rules keyed by primitive name: (arg types, nodes) -> type or None


Rule = Callable[[list, tuple], "Type | None"]
RULES: dict[str, Rule] = {}


def rule(*names):
    def deco(f):
        for n in names:
            RULES[n] = f
        return f
    return deco


def _const_index(node) -> int | None:
    if isinstance(node, G.Const) and isinstance(node.value, float) and node.value.is_integer():
        return int(node.value)
    return None


@rule("tup")
def _tup(ts, nodes):
    return Tup(tuple(ts))


@rule("+", "-")
def _add(ts, nodes):
    out = ts[0] if ts else None
    for t in ts[1:]:
        out = padded(out, t)
    return out if not isinstance(out, AnyT) else None


@rule("*")
def _mul(ts, nodes):
    vecs = [t for t in ts if isinstance(t, Tup)]
    if not vecs:
        return SCALAR if all(_scalarish(t) for t in ts) else None
    return vecs[-1] if len(vecs) == 1 else VECTOR


@rule("/")
def _div(ts, nodes):
    return ts[0] if isinstance(ts[0], Tup) else (SCALAR if all(_scalarish(t) for t in ts) else None)


@rule("neg", "abs", "normalize", "rotate")
def _same_last(ts, nodes):
    return ts[-1] if ts else None


@rule("mux")
def _mux(ts, nodes):
    return padded(ts[1], ts[2]) if len(ts) == 3 else None


class ShapeClash(Exception):
    """Two values that ``mux``/``+``/``-`` certainly cannot combine."""


def padded(a: Type, b: Type) -> Type:
    """The type of combining ``a`` and ``b`` elementwise as ``mux``, ``+`` and
    ``-`` do at run time: the shorter tuple is padded with scalar zeros, a
    tuple never combines with a scalar. Raises ``ShapeClash`` only where
    every value of the types clashes (an unknown length may be anything)."""
    if isinstance(a, FieldT) or isinstance(b, FieldT):
        return FieldT(padded(local(a), local(b)))
    if isinstance(a, (AnyT, Fn)) or isinstance(b, (AnyT, Fn)):
        return ANY
    if _scalarish(a) and _scalarish(b):
        return join(a, b)
    if not (isinstance(a, Tup) and isinstance(b, Tup)):
        tup, other = (a, b) if isinstance(a, Tup) else (b, a)
        raise ShapeClash(f"cannot combine {tup} and {other}")
    if a.elems is None or b.elems is None:
        return Tup(None, join(a.element(None), b.element(None)))
    n = max(len(a.elems), len(b.elems))
    return Tup(tuple(padded(a.elems[i] if i < len(a.elems) else SCALAR,
                            b.elems[i] if i < len(b.elems) else SCALAR) for i in range(n)))


@rule("min", "max")
def _minmax(ts, nodes):
    return join_all(ts)


@rule("elt")
def _elt(ts, nodes):
    if len(ts) == 2 and isinstance(ts[0], Tup):
        return ts[0].element(_const_index(nodes[1]))
    return None


def _nth_rule(k):
    def f(ts, nodes):
        return ts[0].element(k) if ts and isinstance(ts[0], Tup) else None
    return f


for _name, _k in (("1st", 0), ("2nd", 1), ("3rd", 2)):
    RULES[_name] = _nth_rule(_k)


@rule("min-hood", "max-hood", "min-hood+", "max-hood+", "int-hood", "sum-hood")
def _summary_same(ts, nodes):
    return local(ts[0]) if ts and isinstance(ts[0], FieldT) else None


@rule("any-hood", "all-hood", "any-hood+", "all-hood+")
def _summary_bool(ts, nodes):
    return BOOL


@rule("fold-hood*", "fold")
def _fold(ts, nodes):
    return ts[1] if len(ts) >= 2 else None


@rule("fold-hood-plus*")
def _fold_plus(ts, nodes):
    return local(ts[1]) if len(ts) == 2 and isinstance(ts[1], FieldT) else None


@rule("map")
def _map(ts, nodes):
    if len(ts) == 2 and isinstance(ts[1], Tup):
        return Tup(None, ANY) if ts[1].elems is None else Tup((ANY,) * len(ts[1].elems))
    return None


@rule("all")
def _all(ts, nodes):
    return ts[-1] if ts else None


@rule("nul-tup")
def _nul_tup(ts, nodes):
    return Tup(())


@rule("null", "polar-to-rect", "rect-to-polar", "mov", "rgb")
def _same_first(ts, nodes):
    return ts[0] if ts else None


@rule("slice")
def _slice(ts, nodes):
    return TUPLE


# ---------------------------------------------------------------------------
# Inference


def infer(g: G.Graph) -> G.Graph:
    """Annotate every node of an inlined graph with its type.

    Raises ``ProtoTypeError`` naming the operator, the argument position,
    the type found and the type expected, at the argument's span.
    """
    # Binder names are unique after building and inlining, so one mutable
    # environment serves the whole graph (a copy per binding would make
    # memory quadratic in the number of let bindings).
    return g.replace_main(_infer(g.main, {}))


def _infer(n: G.GNode, env: dict) -> G.GNode:
    if isinstance(n, G.Const):
        return G.with_type(n, const_type(n.value))
    if isinstance(n, G.Ref):
        return G.with_type(n, env.get(n.name, ANY))
    if isinstance(n, G.Bind):
        v = _infer(n.value, env)
        env[n.name] = v.type
        body = _infer(n.body, env)
        return dataclasses.replace(n, value=v, body=body, type=body.type)
    if isinstance(n, G.Restrict):
        d = _infer(n.domain, env)
        # A neighbourhood-field test (an `if` inside a hood computation)
        # restricts no points: the mux after it selects per neighbour.
        if isinstance(local(d.type), Tup):
            raise ProtoTypeError(f"restrict expects a boolean domain, got {d.type}", d.span)
        if isinstance(d.type, FieldT) and not _HOOD[0]:
            raise field_test_error(d.span)
        body = _infer(n.body, env)
        return dataclasses.replace(n, domain=d, body=body, type=body.type)
    if isinstance(n, G.Feedback):
        return _infer_feedback(n, env)
    if isinstance(n, G.Nbr):
        body = _infer(n.body, env)
        if isinstance(body.type, FieldT):
            raise nbr_of_field_error(_describe_node(body), body.span)
        if isinstance(body.type, Fn):
            raise ProtoTypeError("nbr expects a local value, got a function", body.span)
        return dataclasses.replace(n, body=body, type=FieldT(body.type))
    if isinstance(n, G.Lam):
        return _infer_lambda(n, env, None)
    if isinstance(n, G.Op):
        return _infer_op(n, env)
    raise InternalError(f"type inference before inlining: {n!r}")


def _describe_node(n: G.GNode) -> str:
    """A short name for the field an nbr was given (the error names it)."""
    while isinstance(n, (G.Bind, G.Restrict)):
        n = n.body
    if isinstance(n, G.Nbr):
        return "(nbr ...)"
    if isinstance(n, G.Op):
        return f"({n.op}{' ...' if n.args else ''})"
    if isinstance(n, G.Ref):
        return n.name.split("#")[0]
    return f"a {n.type}"


def _infer_lambda(n: G.Lam, env: dict, arg_types) -> G.Lam:
    arg_types = arg_types or [ANY] * len(n.params)
    env.update(zip(n.params, arg_types))
    body = _infer(n.body, env)
    return dataclasses.replace(n, body=body, type=Fn(len(n.params)))


def _infer_feedback(n: G.Feedback, env: dict) -> G.Feedback:
    init = _infer(n.init, env)
    if isinstance(init.type, FieldT):
        raise ProtoTypeError(f"feedback expects a local initial value, got {init.type}", init.span)
    # Iterate to a fixed point: the variable's type is the join of the
    # initial value's and the evolved value's (tuple lengths settle at once).
    t = init.type
    for _ in range(4):
        env[n.var] = t
        evolve = _infer(n.evolve, env)
        if isinstance(evolve.type, FieldT):
            raise ProtoTypeError(f"feedback expects a local value to evolve, got {evolve.type}",
                                 evolve.span)
        if incompatible(init.type, evolve.type):
            raise ProtoTypeError(
                f"feedback evolves a {evolve.type} from an initial {init.type}; "
                "they must have the same shape", evolve.span)
        nt = join(init.type, evolve.type)
        if nt == t:
            break
        t = nt
    return dataclasses.replace(n, init=init, evolve=evolve, type=t)


# How many hood computations (summary or neighbourhood fold arguments) the
# node being typed sits in: a field-valued restriction test is legal only
# inside one (it selects per neighbour there; elsewhere it would restrict
# points). The lambda of a fold is typed at depth 0 but runs per edge, where
# tests are local values, not fields.
_HOOD = [0]


def _infer_op(n: G.Op, env: dict) -> G.Op:
    p = lookup(n.op)
    hood = p.kind == "summary" or (p.kind == "higher" and "hood" in p.name)
    args = []
    _HOOD[0] += hood
    try:
        for a in n.args:
            if isinstance(a, G.Lam):
                args.append(a)  # typed below, once the element types are known
            else:
                args.append(_infer(a, env))
    finally:
        _HOOD[0] -= hood
    if p.kind == "higher":
        args = _type_higher_lambdas(p.name, args, env)
    ts = [a.type for a in args]
    sig = parse_signature(p.signature)
    # A summary of a local value sees it on every edge (the observer's own
    # value): (int-hood 1) is the neighbourhood's measure.
    ts = [FieldT(t) if param_pattern(sig, i).startswith("field[")
          and not isinstance(t, (FieldT, AnyT, Fn)) else t for i, t in enumerate(ts)]
    lifted = p.kind in ("pointwise", "random") and any(isinstance(t, FieldT) for t in ts)
    tvars: dict = {}
    for i, (a, t) in enumerate(zip(args, ts)):
        pat = param_pattern(sig, i)
        check_t = local(t) if lifted and not pat.startswith("field[") else t
        if not matches(pat, check_t, tvars):
            raise ProtoTypeError(
                f"{p.name} expects {describe(pat)} as argument {i + 1}, got {t}", a.span)
    locals_ = [local(t) if lifted else t for t in ts]
    r = RULES.get(p.name)
    try:
        out = r(locals_, tuple(args)) if r else None
    except ShapeClash as e:
        # at the operator, where the run-time fault of both engines is located
        raise ProtoTypeError(f"{p.name}: {e}", n.span) from None
    if out is None:
        out = result_type(sig.result, tvars)
    if lifted and not isinstance(out, FieldT):
        out = FieldT(out)
    return dataclasses.replace(n, args=tuple(args), type=out)


def _type_higher_lambdas(name: str, args: list, env: dict) -> list:
    """Type a lambda argument at the element types it will be applied to."""
    out = []
    for i, a in enumerate(args):
        if not isinstance(a, G.Lam):
            out.append(a)
            continue
        others = [x.type for x in args if not isinstance(x, G.Lam)]
        elem = ANY
        if others:
            last = others[-1]
            if isinstance(last, FieldT):
                elem = last.elem
            elif isinstance(last, Tup):
                elem = last.element(None)
        base = others[0] if len(others) >= 2 else elem
        arg_types = [base, elem] if len(a.params) == 2 else [elem] * len(a.params)
        out.append(_infer_lambda(a, env, arg_types))
    return out


def output_type(g: G.Graph) -> Type:
    return g.main.type
