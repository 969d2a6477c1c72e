"""THE table of Proto primitives.

One ``Primitive`` record per primitive: canonical name, aliases, arity, type
signature, family, kind, whether it respects the continuous abstraction, a
one-line doc, and (for the kinds that compute) an implementation over numpy
values (see ``proto_ref.runtime`` for the value representation). The
expander, type inference, the interpreter, constant folding, the emitter
and ``docs/language.md`` all read this table; none keeps a private list.

Special forms (``def fun let let* letfed rep if where select case cond and
or apply defstruct quote once delay fold-time ... restrict nbr fold-hood
fold-hood-plus``) are *not* entries: the expander reduces them to core
forms. ``fold-hood``/``fold-hood-plus`` become the table's ``fold-hood*`` /
``fold-hood-plus*`` applied to an ``Nbr``; ``(id)`` becomes ``mid``.

Signature mini-language (parsed by ``parse_signature``)::

    signature := params "->" type
    params    := "" | type ("," type)* [ "..." ]    ; "..." repeats the last
    type      := "scalar" | "bool" | "symbol" | "vector" | "number"
               | "tuple" | "any" | "fn" | "field[" type "]" | VAR
    VAR       := a single capital letter (a type variable, e.g. T)

``number`` is a scalar or a vector; ``vector`` a tuple of scalars.
Length-dependent results (``+`` of vectors, ``tup``) are refined by the
compiler's per-primitive rules; the signature gives the shape class. The
arity lives in ``min_args``/``max_args``; the signature's ``...`` only says
which type the extra arguments have.

Families follow the paper's Fig. 7: ``pointwise``, ``restriction``,
``feedback``, ``neighbourhood``. Kinds say how an evaluator calls it:

============== ============================================================
``pointwise``  ``impl(*values) -> value`` on rows (points or edges)
``random``     ``impl(rng, *values) -> value``; ``rng`` a
               ``numpy.random.Generator`` the caller seeds
``sensor``     read from the environment; no impl (``env.sense(name)``)
``actuator``   written to the environment; the value is the argument;
               ``null`` is the value when not driven in a round
``measure``    ``impl(hood) -> value over edges`` (nbr-range ...)
``summary``    ``impl(values_over_edges, hood, valid) -> value over points``
``higher``     takes a function argument: ``fold(fn, base, tup)``,
               ``map(fn, tup)``; neighbourhood folds (family
               ``neighbourhood``) are
               ``impl(fn, base, values_over_edges, hood, valid)``
``time``       ``dt``, supplied by the driver
============== ============================================================

Calling conventions shared by every implementation:

* Pointwise arguments all have the same row count (the evaluator broadcasts
  constants and locals before calling); booleans come back as 1.0/0.0.
* Vectors are tuples of scalar arrays. ``+`` ``-`` ``=`` pad the shorter
  vector with zeros (result length = the longer); ``<`` ``>`` ``<=`` ``>=``
  ``min`` ``max`` compare lexicographically, missing elements as zero.
* A shape no primitive accepts (vector + scalar, two vectors to ``*``,
  ``elt`` out of range) raises ``PrimitiveShapeError``; the evaluator turns
  it into a located ``ProtoTypeError``. inf and nan flow silently.
* ``hood`` is a ``runtime.Neighbourhood``; ``valid`` a boolean mask over
  its edges (neighbours absent from the field are invalid).
* Arguments may also be Python numbers or 0-d arrays (constant folding).
  When no argument carries rows at all (only empty tuples, as in
  ``(len (tup))`` or ``(vlen (tup))``) a scalar result is a 0-d array; the
  caller broadcasts it to its row count.
* Higher-order ``fn`` arguments are Python callables on values over the
  same rows; neighbourhood folds call ``fn(acc, value)`` once per edge
  rank with all points at once, keeping ``acc`` where a point has no
  (valid) k-th edge.

Continuity: ``continuous=False`` marks what depends on the number or the
identity of devices and so has no continuum limit (SEMANTICS-MODEL.md):
``sum-hood`` and ``fold-hood*`` grow with the neighbour count;
``rnd``/``rndint`` draw one sample per device; ``mid`` is a device identity.
The ``+`` summaries are NOT flagged: they leave out one point, a set of
measure zero, so for a field continuous at the self edge their continuum
limit is that of the plain summary (the CRF ``distance-to`` converges).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Callable, Optional

FAMILIES = ("pointwise", "restriction", "feedback", "neighbourhood")
KINDS = ("pointwise", "sensor", "actuator", "measure", "summary", "higher",
         "time", "random")


from .prim_impl._base import PrimitiveShapeError  # noqa: E402,F401  (re-exported)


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

    @property
    def names(self) -> tuple:
        return (self.name, *self.aliases)


TABLE: dict[str, Primitive] = {}
_BY_ALIAS: dict[str, str] = {}


def register(p: Primitive) -> Primitive:
    assert p.family in FAMILIES, p
    assert p.kind in KINDS, p
    parse_signature(p.signature)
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


# --------------------------------------------------------------- signatures

@dataclass(frozen=True)
class Signature:
    """A parsed signature: parameter types, whether the last repeats, result.

    Types are strings of the mini-language (``"field[scalar]"``, ``"T"``).
    """

    params: tuple
    variadic: bool
    result: str

    def param(self, i: int) -> str:
        """The type of argument ``i`` (the repeated one past the end)."""
        if i < len(self.params):
            return self.params[i]
        if self.variadic and self.params:
            return self.params[-1]
        raise IndexError(i)


_BASE_TYPES = ("scalar", "bool", "symbol", "vector", "number", "tuple", "any", "fn")
_TYPE_RE = re.compile(r"^(?:%s|[A-Z])$" % "|".join(_BASE_TYPES))


def _check_type(t: str) -> str:
    inner = t
    while inner.startswith("field[") and inner.endswith("]"):
        inner = inner[len("field["):-1]
    if not _TYPE_RE.match(inner):
        raise ValueError(f"bad type {t!r} in signature")
    return t


def parse_signature(text: str) -> Signature:
    """Parse ``"number, scalar... -> number"`` into a ``Signature``."""
    left, arrow, right = text.partition("->")
    if not arrow:
        raise ValueError(f"signature {text!r} has no '->'")
    left = left.strip()
    variadic = left.endswith("...")
    if variadic:
        left = left[:-3].strip()
    params = tuple(_check_type(p.strip()) for p in left.split(",")) if left else ()
    if variadic and not params:
        raise ValueError(f"signature {text!r}: '...' needs a type to repeat")
    return Signature(params, variadic, _check_type(right.strip()))


# --------------------------------------------------------------- the entries

def _prim(name, arity, signature, doc, *, family="pointwise", kind="pointwise",
          aliases=(), continuous=True, impl=None, null=None):
    lo, hi = arity if isinstance(arity, tuple) else (arity, arity)
    return register(Primitive(name, lo, hi, signature, family, kind, doc,
                              tuple(aliases), continuous, impl, null))


from .prim_impl import arith as _a        # noqa: E402  (after the record)
from .prim_impl import compare as _c      # noqa: E402
from .prim_impl import hood as _h         # noqa: E402
from .prim_impl import tuples as _t       # noqa: E402
from .prim_impl import vectors as _v      # noqa: E402

_S1 = "scalar -> scalar"
_S2 = "scalar, scalar -> scalar"

# Arithmetic
_prim("+", (1, None), "number... -> number", "Sum; vectors of different lengths are padded with zeros.", impl=_a.add)
_prim("-", (1, None), "number... -> number", "Difference (first minus the rest); one argument negates; vectors padded.", impl=_a.sub)
_prim("*", (1, None), "number... -> number", "Product of scalars; one argument may be a vector, which is scaled.", impl=_a.mul)
_prim("/", (1, None), "number, scalar... -> number", "Quotient (a vector may be divided by scalars); (/ 1 0) = inf, 0/0 = nan.", impl=_a.div)
_prim("neg", 1, "number -> number", "Negation (elementwise on vectors).", impl=_a.neg)
_prim("mod", 2, _S2, "Modulo as MIT Proto computes it: result in [0, |d|), (mod -7 3) = 2, (mod 7 -3) = 1.", impl=_a.mod)
_prim("rem", 2, _S2, "Remainder with the sign of the dividend (C fmod).", impl=_a.rem)
_prim("pow", 2, _S2, "x raised to the power y.", impl=_a.pow_)
_prim("exp", 1, _S1, "e to the power x.", impl=_a.exp)
_prim("log", 1, _S1, "Natural logarithm; log 0 = -inf, negative gives nan.", impl=_a.log)
_prim("log10", 1, _S1, "Base-10 logarithm.", impl=_a.log10)
_prim("logn", 2, _S2, "(logn x b): logarithm of x in base b.", impl=_a.logn)
_prim("floor", 1, _S1, "Largest integer not above x.", impl=_a.floor)
_prim("ceil", 1, _S1, "Smallest integer not below x.", impl=_a.ceil)
_prim("round", 1, _S1, "Nearest integer, halves away from zero (C round).", impl=_a.round_)
_prim("abs", 1, "number -> number", "Absolute value (elementwise on vectors).", impl=_a.abs_)
_prim("sqrt", 1, _S1, "Square root; negative gives nan.", impl=_a.sqrt)
_prim("max", (1, None), "number... -> number", "Maximum; vectors compare lexicographically, missing elements as zero.", impl=_c.maximum)
_prim("min", (1, None), "number... -> number", "Minimum; vectors compare lexicographically, missing elements as zero.", impl=_c.minimum)
_prim("denormalize", 3, "scalar, scalar, scalar -> scalar", "(denormalize x lo hi) = lo + x (hi - lo): a unit-interval value back to [lo, hi].", impl=_a.denormalize)
_prim("denormalizeN", 2, _S2, "(denormalizeN x n): a unit-interval value to an integer in 0..n-1 (floor(x n), clamped).", impl=_a.denormalize_n)

# Trigonometry
for _name, _doc in (("sin", "Sine (radians)."), ("cos", "Cosine (radians)."),
                    ("tan", "Tangent (radians)."), ("asin", "Arc sine; outside [-1, 1] gives nan."),
                    ("acos", "Arc cosine; outside [-1, 1] gives nan."),
                    ("sinh", "Hyperbolic sine."), ("cosh", "Hyperbolic cosine."),
                    ("tanh", "Hyperbolic tangent."), ("asinh", "Inverse hyperbolic sine."),
                    ("acosh", "Inverse hyperbolic cosine; below 1 gives nan."),
                    ("atanh", "Inverse hyperbolic tangent; +-1 gives +-inf.")):
    _prim(_name, 1, _S1, _doc, impl=_a.UNARY_TRIG[_name])
_prim("atan2", 2, _S2, "(atan2 y x): angle of the point (x, y), y first.", impl=_a.atan2)

# Comparison and logic
_prim("=", 2, "any, any -> bool", "Equality; vectors padded with zeros, symbols by identity.", impl=_c.eq)
_prim("<", 2, "number, number -> bool", "Less than; lexicographic on vectors, missing elements as zero.", impl=_c.lt)
_prim(">", 2, "number, number -> bool", "Greater than; lexicographic on vectors.", impl=_c.gt)
_prim("<=", 2, "number, number -> bool", "At most; lexicographic on vectors.", impl=_c.le)
_prim(">=", 2, "number, number -> bool", "At least; lexicographic on vectors.", impl=_c.ge)
_prim("is-zero", 1, "scalar -> bool", "True where x = 0.", aliases=("zero?",), impl=_c.is_zero)
_prim("is-neg", 1, "scalar -> bool", "True where x < 0.", aliases=("neg?",), impl=_c.is_neg)
_prim("is-pos", 1, "scalar -> bool", "True where x > 0.", aliases=("pos?",), impl=_c.is_pos)
_prim("not", 1, "bool -> bool", "Logical negation (non-zero is true).", impl=_c.not_)
_prim("xor", 2, "bool, bool -> bool", "Exclusive or.", impl=_c.xor)
_prim("muxand", (1, None), "bool... -> bool", "And with every argument evaluated (no restriction).", impl=_c.muxand)
_prim("muxor", (1, None), "bool... -> bool", "Or with every argument evaluated (no restriction).", impl=_c.muxor)
_prim("mux", 3, "bool, T, T -> T", "(mux test a b): a where test is true, else b; both evaluated; tuples elementwise.", impl=_c.mux)
_prim("all", (1, None), "any... -> any", "Evaluates every argument; its value is the last one.", impl=_c.all_)
_prim("null", 1, "T -> T", "The zero value shaped like its argument: 0, or a tuple of nulls.", impl=_t.null)

# Random (cont.)
_prim("rnd", 2, _S2, "(rnd lo hi): uniform random in [lo, hi), one draw per device and round.", kind="random", continuous=False, impl=_a.rnd)
_prim("rndint", 1, _S1, "(rndint n): uniform random integer in 0..n-1, one draw per device and round.", kind="random", continuous=False, impl=_a.rndint)

# Vectors
_prim("vdot", 2, "vector, vector -> scalar", "Dot product; the shorter vector padded with zeros.", impl=_v.vdot)
_prim("vlen", 1, "vector -> scalar", "Euclidean length.", impl=_v.vlen)
_prim("normalize", 1, "vector -> vector", "Unit vector in the same direction; the zero vector stays zero.", impl=_v.normalize)
_prim("polar-to-rect", 1, "vector -> vector", "(r theta) to (x y).", impl=_v.polar_to_rect)
_prim("rect-to-polar", 1, "vector -> vector", "(x y) to (r theta), theta = atan2 y x.", impl=_v.rect_to_polar)
_prim("rotate", 2, "scalar, vector -> vector", "(rotate angle v): v turned by angle (radians) counter-clockwise; 3D about z.", impl=_v.rotate)

# Tuples
_prim("tup", (0, None), "any... -> tuple", "A tuple of the arguments.", aliases=("tuple",), impl=_t.tup)
_prim("len", 1, "tuple -> scalar", "Number of elements.", impl=_t.len_)
_prim("elt", 2, "tuple, scalar -> any", "(elt t i): element i (from 0); i a constant; out of range is an error.", impl=_t.elt)
_prim("1st", 1, "tuple -> any", "Element 0.", impl=_t.first)
_prim("2nd", 1, "tuple -> any", "Element 1.", impl=_t.second)
_prim("3rd", 1, "tuple -> any", "Element 2.", impl=_t.third)
_prim("nul-tup", 0, "-> tuple", "The empty tuple.", impl=_t.nul_tup)
_prim("slice", 3, "tuple, scalar, scalar -> tuple", "(slice t i j): elements i..j-1 (constant bounds, clipped to the tuple).", impl=_t.slice_)
_prim("find", 2, "any, tuple -> bool", "(find x t): true where some element of t equals x.", impl=_t.find)
_prim("position", 2, "any, tuple -> scalar", "(position x t): index of the first element equal to x, -1 if none.", impl=_t.position)
_prim("assoc", 2, "any, tuple -> tuple", "(assoc k t): the first element of t (a tuple of tuples) whose 1st is k; nulls if none.", impl=_t.assoc)
_prim("fold", 3, "fn, T, tuple -> T", "(fold f base t): f(... f(f(base, t0), t1) ..., tn-1).", kind="higher", impl=_t.fold)
_prim("map", 2, "fn, tuple -> tuple", "(map f t): the tuple of f applied to each element.", kind="higher", impl=_t.map_)

# Time
_prim("dt", 0, "-> scalar", "Time since this point's previous evaluation; 0 at its first.", family="feedback", kind="time")

# Sensors and geometry (the platform supplies them)
for _name, _sig, _doc, _al, _cont in (
        ("mid", "-> scalar", "The device's unique id (symmetry breaking).", (), False),
        ("coord", "-> vector", "Position estimate of the device.", (), True),
        ("area", "-> scalar", "Measure weight of the device (area it stands for).", (), True),
        ("density", "-> scalar", "Density of devices around this one.", (), True),
        ("hood-radius", "-> scalar", "Communication range.", ("radio-range", "comm-range"), True),
        ("speed", "-> scalar", "Current speed of the device.", (), True),
        ("bearing", "-> scalar", "Heading of the device (radians).", (), True),
        ("sense", "scalar -> scalar", "(sense i): user sensor i, i in 1..3.", (), True),
        ("is-orange", "-> bool", "User sensor 1 (= (sense 1)).", (), True),
        ("is-purple", "-> bool", "User sensor 2 (= (sense 2)).", (), True),
        ("is-light", "-> bool", "Light sensor.", (), True),
        ("button", "-> bool", "Button pressed.", (), True),
        ("radius", "-> scalar", "Body radius of the device.", (), True),
        ("wall-bump", "-> bool", "True while the body touches a wall.", (), True)):
    _prim(_name, (1, 1) if _name == "sense" else 0, _sig, _doc, kind="sensor",
          aliases=_al, continuous=_cont)

# Actuators: each returns its argument; ``null`` is its value when not driven.
for _name, _arity, _sig, _doc, _null in (
        ("mov", 1, "vector -> vector", "Velocity request (m/s); missing elements zero, extra ignored.", (0.0, 0.0, 0.0)),
        ("red", 1, "scalar -> scalar", "Red LED intensity.", 0.0),
        ("green", 1, "scalar -> scalar", "Green LED intensity.", 0.0),
        ("blue", 1, "scalar -> scalar", "Blue LED intensity.", 0.0),
        ("leds", 1, "scalar -> scalar", "All LEDs at one intensity.", 0.0),
        ("rgb", 1, "vector -> vector", "LED colour (r g b).", (0.0, 0.0, 0.0)),
        ("flex", 1, "scalar -> scalar", "Joint angle (Topobo).", 0.0),
        ("clone", 1, "bool -> bool", "Reproduce the device where true.", 0.0),
        ("die", 1, "bool -> bool", "Remove the device where true.", 0.0),
        ("probe", 2, "T, scalar -> T", "(probe v i): expose v on debug channel i; returns v.", 0.0),
        ("set-dt", 1, "scalar -> scalar", "Request the round period; 0 (not driven) keeps the platform's.", 0.0)):
    _prim(_name, _arity, _sig, _doc, kind="actuator", null=_null)

# Neighbourhood measures: fields over the edges of each point.
_prim("nbr-range", 0, "-> field[scalar]", "Distance to each neighbour.", family="neighbourhood", kind="measure", impl=_h.nbr_range)
_prim("nbr-vec", 0, "-> field[vector]", "Vector to each neighbour in local coordinates.", family="neighbourhood", kind="measure", impl=_h.nbr_vec)
_prim("nbr-angle", 0, "-> field[scalar]", "Bearing of each neighbour (atan2 of nbr-vec).", family="neighbourhood", kind="measure", aliases=("nbr-bearing",), impl=_h.nbr_angle)
_prim("nbr-lag", 0, "-> field[scalar]", "Age of each neighbour's value (s).", family="neighbourhood", kind="measure", impl=_h.nbr_lag)
_prim("is-self", 0, "-> field[bool]", "True on the point's own edge.", family="neighbourhood", kind="measure", impl=_h.is_self)
_prim("infinitesimal", 0, "-> field[scalar]", "Measure weight of each neighbour (the dV of int-hood).", family="neighbourhood", kind="measure", impl=_h.infinitesimal)

# Summaries: field over edges -> local value.
for _name, _doc, _cont, _impl in (
        ("min-hood", "Minimum over the neighbourhood (lexicographic on tuples); inf if empty.", True, _h.min_hood),
        ("max-hood", "Maximum over the neighbourhood (lexicographic on tuples); -inf if empty.", True, _h.max_hood),
        ("any-hood", "True if some neighbour's value is true.", True, _h.any_hood),
        ("all-hood", "True if every neighbour's value is true.", True, _h.all_hood),
        ("int-hood", "Integral over the neighbourhood: sum of f(y) w(y).", True, _h.int_hood),
        ("min-hood+", "min-hood excluding the point itself.", True, _h.min_hood_plus),
        ("max-hood+", "max-hood excluding the point itself.", True, _h.max_hood_plus),
        ("any-hood+", "any-hood excluding the point itself.", True, _h.any_hood_plus),
        ("all-hood+", "all-hood excluding the point itself.", True, _h.all_hood_plus),
        ("sum-hood", "Plain sum over the neighbourhood (grows with the neighbour count).", False, _h.sum_hood)):
    _sig = "field[bool] -> bool" if _name.startswith(("any", "all")) else "field[T] -> T"
    _prim(_name, 1, _sig, _doc, family="neighbourhood", kind="summary",
          continuous=_cont, impl=_impl)

_prim("fold-hood*", 3, "fn, T, field[U] -> T", "(fold-hood* f base field): f(acc, value) folded over the neighbours.", family="neighbourhood", kind="higher", continuous=False, impl=_h.fold_hood)
_prim("fold-hood-plus*", 2, "fn, field[T] -> T", "(fold-hood-plus* f field): f(acc, value) over the neighbours and the point, from the first (no base).", family="neighbourhood", kind="higher", continuous=False, impl=_h.fold_hood_plus)

del _name, _doc, _sig, _al, _cont, _impl, _arity, _null
