"""Hypothesis strategies: well-typed Proto programs and scenarios.

Programs are built as typed trees and printed to Proto text (the approach of
hypothesmith's ``cst.py``): every generated program reads, expands, type
checks and runs, so a failure is a disagreement between the two paths, not a
malformed input. The generator covers the four families of the paper's
Fig. 7 — pointwise, restriction (``if``, nested, ``and``/``or``), feedback
(``rep``, ``letfed`` with tuple state, ``delay``) and neighbourhood (``nbr``
of scalars, booleans and vectors, every continuous and discrete summary,
``fold-hood`` with lambdas, field arithmetic) — plus library functions.

``Flags`` narrows the language for metamorphic properties: e.g. programs
that must be invariant under rotation may not read ``coord`` or
``nbr-vec``; programs compared across device permutations may not read
``mid`` or ``rnd``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from hypothesis import settings
from hypothesis import strategies as st
from hypothesis import target


def budget(n: int):
    """``settings`` for a property that runs ``n`` examples under the ``ci``
    profile, scaled with the loaded profile (``dev`` fewer, ``thorough``
    many more), so per-test counts never pin a profile's size."""
    scale = settings.default.max_examples / 40.0
    return settings(max_examples=max(2, int(round(n * scale))))

SCALAR, BOOL, VEC = "scalar", "bool", "vector"


@dataclass(frozen=True)
class Flags:
    """Which parts of the language a generated program may use."""

    coords: bool = True        # coord, nbr-vec, nbr-angle (not rotation invariant)
    ids: bool = False          # mid (not permutation invariant)
    discrete: bool = True      # sum-hood, + variants, fold-hood (count dependent)
    motion: bool = False       # wrap the output in (mov ...)
    library: bool = True       # calls to library functions
    max_depth: int = 4


@dataclass(frozen=True)
class Scope:
    """Variables in scope by type; ``in_nbr`` marks the argument of an nbr
    (which may itself use nbr and summaries: each inner nbr is its own
    export), kept so a generated nbr argument stays shallow."""

    scalars: tuple = ()
    bools: tuple = ()
    vectors: tuple = ()
    in_nbr: bool = False
    depth: int = 0
    fresh: int = 0

    def deeper(self, **kw) -> "Scope":
        return replace(self, depth=self.depth + 1, **kw)

    def with_var(self, typ: str, name: str) -> "Scope":
        key = {SCALAR: "scalars", BOOL: "bools", VEC: "vectors"}[typ]
        return replace(self, **{key: getattr(self, key) + (name,)})


def _num(x: float) -> str:
    if float(x).is_integer():
        return str(int(x))
    return repr(float(x))


small_numbers = st.one_of(
    st.integers(-5, 5).map(float),
    st.sampled_from([0.5, -0.25, 1.5, 2.5, 10.0, 0.1]),
)


def _leaf(typ: str, scope: Scope, flags: Flags):
    options = []
    if typ == SCALAR:
        options.append(small_numbers.map(_num))
        options.append(st.sampled_from(["(dt)", "(sense 1)", "(hood-radius)"]))
        if scope.scalars:
            options.append(st.sampled_from(scope.scalars))
        if flags.ids:
            options.append(st.just("(mid)"))
        if flags.coords:
            options.append(st.sampled_from(["(1st (coord))", "(2nd (coord))"]))
    elif typ == BOOL:
        options.append(st.sampled_from(["#t", "#f", "(> (sense 1) 0)"]))
        if scope.bools:
            options.append(st.sampled_from(scope.bools))
    else:
        options.append(st.tuples(small_numbers, small_numbers).map(
            lambda p: f"(tup {_num(p[0])} {_num(p[1])})"))
        if scope.vectors:
            options.append(st.sampled_from(scope.vectors))
        if flags.coords:
            options.append(st.just("(coord)"))
    return st.one_of(options)


@st.composite
def expression(draw, typ: str, scope: Scope = Scope(), flags: Flags = Flags()):
    """A well-typed expression of ``typ`` (scalar, bool or vector)."""
    if scope.depth >= flags.max_depth or draw(st.integers(0, 9)) < 2:
        return draw(_leaf(typ, scope, flags))
    builders = _BUILDERS[typ]
    allowed = [b for b in builders if _allowed(b, scope, flags)]
    build = draw(st.sampled_from(allowed))
    return draw(build(typ, scope, flags))


def _allowed(builder, scope: Scope, flags: Flags) -> bool:
    needs = getattr(builder, "needs", ())
    # nbr over a local computed with nbr is legal; allow one level of it
    # (deeper is legal too, only slower to generate and run)
    if "nbr" in needs and scope.in_nbr and scope.depth > 2:
        return False
    if "discrete" in needs and not flags.discrete:
        return False
    if "coords" in needs and not flags.coords:
        return False
    if "library" in needs and not flags.library:
        return False
    return True


def _needs(*what):
    def mark(f):
        f.needs = what
        return f
    return mark


def sub(typ, scope, flags):
    return expression(typ, scope.deeper(), flags)


# --- pointwise --------------------------------------------------------------

def _arith(typ, scope, flags):
    op = st.sampled_from(["+", "-", "*", "max", "min"])
    return st.builds(lambda o, a, b: f"({o} {a} {b})", op, sub(SCALAR, scope, flags),
                     sub(SCALAR, scope, flags))


def _unary(typ, scope, flags):
    op = st.sampled_from(["abs", "neg", "floor", "sqrt", "exp"])
    return st.builds(lambda o, a: f"({o} {a})", op, sub(SCALAR, scope, flags))


def _mod(typ, scope, flags):
    return st.builds(lambda a, b: f"(mod {a} {b})", sub(SCALAR, scope, flags),
                     st.sampled_from(["3", "-3", "2.5"]))


def _compare(typ, scope, flags):
    op = st.sampled_from(["<", ">", "<=", ">=", "="])
    return st.builds(lambda o, a, b: f"({o} {a} {b})", op, sub(SCALAR, scope, flags),
                     sub(SCALAR, scope, flags))


def _logic(typ, scope, flags):
    op = st.sampled_from(["and", "or", "xor", "muxand", "muxor"])
    return st.builds(lambda o, a, b: f"({o} {a} {b})", op, sub(BOOL, scope, flags),
                     sub(BOOL, scope, flags))


def _not(typ, scope, flags):
    return sub(BOOL, scope, flags).map(lambda a: f"(not {a})")


def _mux(typ, scope, flags):
    return st.builds(lambda c, a, b: f"(mux {c} {a} {b})", sub(BOOL, scope, flags),
                     sub(typ, scope, flags), sub(typ, scope, flags))


def _vlen(typ, scope, flags):
    return sub(VEC, scope, flags).map(lambda v: f"(vlen {v})")


def _elt(typ, scope, flags):
    return st.builds(lambda v, i: f"(elt {v} {i})", sub(VEC, scope, flags), st.sampled_from([0, 1]))


def _vec_make(typ, scope, flags):
    return st.builds(lambda a, b: f"(tup {a} {b})", sub(SCALAR, scope, flags), sub(SCALAR, scope, flags))


def _vec_arith(typ, scope, flags):
    return st.one_of(
        st.builds(lambda a, b: f"(+ {a} {b})", sub(VEC, scope, flags), sub(VEC, scope, flags)),
        st.builds(lambda a, b: f"(- {a} {b})", sub(VEC, scope, flags), sub(VEC, scope, flags)),
        st.builds(lambda k, v: f"(* {k} {v})", sub(SCALAR, scope, flags), sub(VEC, scope, flags)),
        sub(VEC, scope, flags).map(lambda v: f"(normalize {v})"),
    )


# --- restriction ------------------------------------------------------------

def _if(typ, scope, flags):
    return st.builds(lambda c, a, b: f"(if {c} {a} {b})", sub(BOOL, scope, flags),
                     sub(typ, scope, flags), sub(typ, scope, flags))


# --- feedback ---------------------------------------------------------------

@st.composite
def _rep(draw, typ, scope, flags):
    name = f"r{scope.depth}_{draw(st.integers(0, 99))}"
    init = draw(sub(typ, scope, flags))
    inner = scope.with_var(typ, name)
    evolve = draw(sub(typ, inner, flags))
    return f"(rep {name} {init} {evolve})"


@st.composite
def _letfed_pair(draw, typ, scope, flags):
    """Tuple state through a tuple pattern: ``letfed (((tup a b) ...)) ...``."""
    a, b = f"a{scope.depth}", f"b{scope.depth}"
    inner = scope.with_var(SCALAR, a).with_var(SCALAR, b)
    ea = draw(sub(SCALAR, inner, flags))
    eb = draw(sub(SCALAR, inner, flags))
    ia = draw(small_numbers.map(_num))
    ib = draw(small_numbers.map(_num))
    body = draw(sub(SCALAR, inner, flags))
    return f"(letfed (((tup {a} {b}) (tup {ia} {ib}) (tup {ea} {eb}))) {body})"


def _delay(typ, scope, flags):
    return sub(SCALAR, scope, flags).map(lambda a: f"(delay {a} 0)")


def _timer(typ, scope, flags):
    return st.just("(rep t 0 (+ t (dt)))")


# --- neighbourhood ----------------------------------------------------------

def _field(typ, scope, flags):
    """A field expression of local type ``typ`` (inside a summary)."""
    inner = scope.deeper(in_nbr=True)
    nbr = expression(typ, inner, flags).map(lambda e: f"(nbr {e})")
    opts = [nbr]
    if typ == SCALAR:
        opts.append(st.just("(nbr-range)"))
        opts.append(st.builds(lambda e: f"(* (nbr-range) {e})", expression(SCALAR, inner, flags)))
        opts.append(st.builds(lambda e: f"(+ (nbr {e}) (nbr-range))", expression(SCALAR, inner, flags)))
        opts.append(st.builds(lambda e, k: f"(* (nbr {e}) {k})", expression(SCALAR, inner, flags),
                              expression(SCALAR, inner, flags)))
        opts.append(st.just("(nbr-lag)"))
    if typ == VEC and flags.coords:
        opts.append(st.just("(nbr-vec)"))
        opts.append(st.builds(lambda e: f"(* (nbr {e}) (normalize (nbr-vec)))",
                              expression(SCALAR, inner, flags)))
    if typ == BOOL:
        opts.append(st.builds(lambda e: f"(< (nbr-range) {e})", expression(SCALAR, inner, flags)))
    # an if on a neighbourhood-field test selects per neighbour (no restriction)
    opts.append(st.builds(lambda k, a, b: f"(if (< (nbr-range) {k}) {a} {b})",
                          expression(SCALAR, inner, flags), nbr, nbr))
    # an if on a local test whose branches are both fields: the branch taken
    # keeps its neighbours (and a measure in it sees only that branch's)
    local_test = expression(BOOL, scope.deeper(), flags)
    opts.append(st.builds(lambda c, a, b: f"(if {c} {a} {b})", local_test, nbr, nbr))
    if typ == SCALAR:
        opts.append(st.builds(lambda c, e: f"(if {c} (nbr {e}) (nbr-range))", local_test,
                              expression(SCALAR, inner, flags)))
    return st.one_of(opts)


@_needs("nbr")
def _summary_scalar(typ, scope, flags):
    ops = ["min-hood", "max-hood", "int-hood"]
    if flags.discrete:
        ops += ["sum-hood", "min-hood+", "max-hood+"]
    return st.builds(lambda o, f: f"({o} {f})", st.sampled_from(ops), _field(SCALAR, scope, flags))


@_needs("nbr")
def _summary_bool(typ, scope, flags):
    ops = ["any-hood", "all-hood"]
    if flags.discrete:
        ops += ["any-hood+", "all-hood+"]
    return st.builds(lambda o, f: f"({o} {f})", st.sampled_from(ops), _field(BOOL, scope, flags))


@_needs("nbr")
def _summary_vec(typ, scope, flags):
    return _field(VEC, scope, flags).map(lambda f: f"(int-hood {f})")


@_needs("nbr", "discrete")
def _fold_hood(typ, scope, flags):
    fn = st.sampled_from(["(fun (a b) (+ a b))", "(fun (a b) (max a b))", "(fun (a b) (min a (* 2 b)))"])
    return st.builds(lambda f, e: f"(fold-hood {f} 0 {e})", fn,
                     expression(SCALAR, scope.deeper(in_nbr=True), flags))


# --- library ----------------------------------------------------------------

@_needs("nbr", "library")
def _library_scalar(typ, scope, flags):
    src = sub(BOOL, scope.deeper(in_nbr=False), flags)
    return st.one_of(
        src.map(lambda s: f"(distance-to {s})"),
        src.map(lambda s: f"(simple-distance-to {s})"),
        st.builds(lambda s, v: f"(broadcast {s} {v})", src, sub(SCALAR, scope, flags)),
    )


@_needs("nbr", "library")
def _library_bool(typ, scope, flags):
    return st.builds(lambda s, d: f"(dilate {s} {d})", sub(BOOL, scope, flags),
                     st.sampled_from(["5", "10", "20"]))


# Neighbourhood builders are listed three times: they are what the paths
# disagree on most easily (timing, alignment, measures), so they get weight.
_BUILDERS = {
    SCALAR: [_arith, _unary, _mod, _mux, _if, _rep, _letfed_pair, _delay, _timer, _vlen, _elt,
             _fold_hood, _library_scalar] + [_summary_scalar] * 3,
    BOOL: [_compare, _logic, _not, _mux, _if, _rep, _library_bool] + [_summary_bool] * 3,
    VEC: [_vec_make, _vec_arith, _mux, _if, _rep] + [_summary_vec] * 3,
}


@st.composite
def programs(draw, flags: Flags = Flags(), types=(SCALAR, BOOL, VEC)):
    """Proto program text with its output type; deeper programs are targeted."""
    typ = draw(st.sampled_from(types))
    text = draw(expression(typ, Scope(), flags))
    if flags.motion:
        vec = text if typ == VEC else f"(tup {text if typ == SCALAR else '(mux ' + text + ' 1 0)'} 0)"
        text = f"(mov {vec})"
        typ = VEC
    target(float(text.count("(")), label="program size")
    target(float(text.count("nbr")), label="neighbourhood operations")
    return text, typ


# --- scenarios --------------------------------------------------------------

MANIFOLDS = {
    # a plain box, a box with a wall-like hole (line of sight blocked), and two
    # disjoint boxes (a disconnected manifold)
    "box": {"kind": "box", "lo": [0.0, 0.0], "hi": [1.0, 1.0]},
    "holed": {"kind": "box", "lo": [0.0, 0.0], "hi": [1.0, 1.0],
              "obstacles": [{"kind": "box", "lo": [0.4, 0.1], "hi": [0.6, 0.7]}]},
    "split": {"kind": "union", "parts": [{"kind": "box", "lo": [0.0, 0.0], "hi": [0.4, 1.0]},
                                          {"kind": "box", "lo": [0.6, 0.0], "hi": [1.0, 1.0]}]},
}


def _scaled(spec, k: float):
    """A manifold spec with every coordinate multiplied by ``k``."""
    if isinstance(spec, dict):
        return {key: (_scaled(v, k) if key in ("lo", "hi", "obstacles", "parts") else v)
                for key, v in spec.items()}
    if isinstance(spec, list):
        return [_scaled(v, k) if isinstance(v, (dict, list)) else v * k for v in spec]
    return spec


@dataclass(frozen=True)
class SmallScenario:
    """Devices in a 2D manifold (box, holed or disconnected), a range, a seed."""

    n: int
    width: float
    radius: float
    rounds: int
    seed: int
    placement: str
    manifold_name: str = "box"

    def manifold_spec(self) -> dict:
        return _scaled(MANIFOLDS[self.manifold_name], self.width)

    def manifold(self):
        from proto_ref.space.manifold import Manifold

        return Manifold.from_spec(self.manifold_spec())

    @property
    def line_of_sight(self) -> bool:
        return self.manifold_name == "holed"

    def positions(self) -> np.ndarray:
        rng = np.random.default_rng(self.seed)
        if self.manifold_name != "box":
            from proto_ref.space.placement import uniform

            return uniform(self.manifold(), self.n, rng)
        if self.placement == "grid":
            k = int(np.ceil(np.sqrt(self.n)))
            xs, ys = np.meshgrid(np.arange(k), np.arange(k))
            pts = np.c_[xs.ravel(), ys.ravel()][: self.n].astype(float)
            return pts * (self.width / max(k, 1))
        if self.placement == "line":
            x = np.linspace(0.0, self.width, self.n)
            return np.c_[x, np.zeros(self.n)]
        return rng.uniform(0.0, self.width, size=(self.n, 2))

    def describe(self) -> str:
        return (f"n={self.n} manifold={self.manifold_name} width={self.width} "
                f"radius={self.radius} rounds={self.rounds} seed={self.seed} "
                f"placement={self.placement}")


@st.composite
def small_scenarios(draw, max_devices: int = 60, max_rounds: int = 6, manifolds=tuple(MANIFOLDS)):
    # mostly small swarms (fast), one time in ten up to a few hundred devices
    big = draw(st.integers(0, 9)) == 0
    n = draw(st.integers(1, 4 * max_devices if big else max_devices))
    width = draw(st.sampled_from([10.0, 30.0, 60.0]))
    radius = draw(st.sampled_from([5.0, 10.0, 20.0]))
    rounds = draw(st.integers(1, max_rounds))
    seed = draw(st.integers(0, 2**16))
    placement = draw(st.sampled_from(["uniform", "grid", "line"]))
    manifold = draw(st.sampled_from(manifolds))
    return SmallScenario(n, width, radius, rounds, seed, placement, manifold)
