"""The denotational interpreter: each core form denotes a field over the
medium, computed for all points at once.

An ``Evaluator`` runs one *round* (an instantaneous evaluation of the
program at every point of a batch) per call of ``step``; it implements the
round interface of ``proto_ref.runtime`` (``RoundInput`` → ``RoundOutput``)
and keeps the feedback state of its points between rounds. The rules are
those of SEMANTICS-MODEL.md (stated formally in ``docs/semantics.md``):

* every sub-expression is computed on all rows; a *domain* (a boolean mask
  over points) says which rows mean anything. ``Restrict`` narrows the
  domain to ``mask ∧ test``; rows outside it are garbage that is never
  exported, stored or actuated (floating-point warnings are silenced so
  garbage cannot raise);
* ``Rep``: a point in the feedback's domain at both its previous and its
  current evaluation reads its previous value, every other point the
  initial value (state resets in the branch not taken);
* ``Nbr e`` at x: x's own current value on the self edge, and for each
  neighbour y the value y exported at its previous evaluation, valid only
  if y was in the domain of this very ``Nbr`` (alignment: state and exports
  are keyed by the node's *path* in the program with every call inlined,
  so a ``Nbr`` in the other branch of an ``if`` — or the same source node
  reached through another call site — is a different export).

Keys are tuples of child indices from the root of ``main`` through the
bodies of called functions (see ``path_key``).
"""

from __future__ import annotations


import numpy as np

from ..language import primitives as _primitives
from ..language.core import Call, Lambda, Let, Lit, Nbr, Prim, Rep, Restrict, Var
from ..language.expand import field_maker, field_test_error, nbr_of_field_error
from ..language.loader import recursion_headroom
from ..language.errors import (InternalError, ProtoArityError, ProtoFormError,
                               ProtoNameError, ProtoRuntimeError, ProtoTypeError)
from ..runtime import (Actuation, ChannelError, RoundInput, RoundOutput, mux_validity,
                       probe_channel, resolve_actuations)
from .values import (Closure, EdgeBroadcast, Field, assign, constant, describe, lift_args, rows,
                     scatter, select, take, truth, zeros_like)


_ShapeError = getattr(_primitives, "PrimitiveShapeError", None)
_SHAPE_ERRORS = ((_ShapeError,) if isinstance(_ShapeError, type) else ()) + (
    ValueError, TypeError, IndexError)


def path_key(path) -> tuple:
    """Flatten a linked path ``(parent, index)`` into a tuple of indices."""
    out = []
    while path:
        path, i = path
        out.append(i)
    return tuple(reversed(out))


class Evaluator:
    """The reference evaluator of one program over a fixed set of points.

    Args:
        program: a loaded ``core.Program``.
        rng: the generator every random primitive draws from.
    """

    def __init__(self, program, rng: np.random.Generator | None = None):
        self.program = program
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self._defs = {d.name: d for d in program.defs}
        self._state: dict = {}          # key -> (value over points, domain mask)
        self._prims: dict = {}
        self._hood = None
        self._measures: dict = {}       # measure name -> field, for the current hood
        self._forms = {Lit: self._lit, Var: self._var, Prim: self._prim, Let: self._let,
                       Lambda: self._lambda, Call: self._call, Restrict: self._restrict,
                       Rep: self._rep, Nbr: self._nbr}
        self._kinds = {"pointwise": self._pointwise, "sensor": self._sensor,
                       "actuator": self._actuator, "measure": self._measure,
                       "summary": self._summary, "higher": self._higher,
                       "time": self._time, "random": self._random}

    # ------------------------------------------------------------------ round
    def step(self, inp: RoundInput) -> RoundOutput:
        """Evaluate the program once at every point of ``inp.hood``."""
        hood = inp.hood
        if hood is not self._hood:
            # Measures depend on the neighbourhood only: keep them while it lasts.
            self._measures = {}
            self._edges = EdgeBroadcast(hood)
            self._all_valid = np.ones(hood.n_edges, dtype=bool)
            # (a hood that knows its self edges says so: a row subset
            # builds them from its rows, not from a pass over its edges)
            idx = getattr(hood, "self_edges", None)
            self._self_idx = np.flatnonzero(hood.is_self) if idx is None else idx
            own = getattr(hood, "self_rows", None)
            self._self_src = np.asarray(hood.src)[self._self_idx] if own is None else own
        self._inp, self._hood, self._n = inp, hood, hood.n
        self._rows = hood.n
        self._new_state, self._exports, self._actuations = {}, {}, []
        self._fn_depth = self._hood_depth = 0
        mask = np.ones(hood.n, dtype=bool)
        # Deep library programs recurse two Python frames per core node: the
        # same headroom as the front end's passes, for this call only.
        with np.errstate(all="ignore"), recursion_headroom(self.program.main.span):
            value = self.ev(self.program.main, {}, mask, ())
            if isinstance(value, (Field, Closure)):
                raise ProtoTypeError(
                    f"the program's value is {describe(value)}; a program must produce a "
                    "local value (summarise a field with a hood summary)",
                    self.program.main.span)
            actuators = self._resolve_actuators()
        self._state = self._new_state     # feedback not reached this round resets
        return RoundOutput(value=value, exports=self._exports, actuators=actuators)

    def ev(self, node, env: dict, mask, path):
        """The value of ``node`` under ``env`` on the domain ``mask``."""
        try:
            form = self._forms[type(node)]
        except KeyError:
            raise InternalError(f"not a core node: {node!r}") from None
        return form(node, env, mask, path)

    # ------------------------------------------------------------ core forms
    def _lit(self, node, env, mask, path):
        c = node.value
        if type(c) is float or type(c) is int:
            # (runtime.constant's number case, without its tests and import)
            return np.full(self._rows, float(c))
        return constant(c, self._rows)

    def _var(self, node, env, mask, path):
        if node.name in env:
            return self._adapt(env[node.name], node)
        d = self._defs.get(node.name)
        if d is not None:
            return Closure(d.params, d.body, {}, d.name)
        raise ProtoNameError(f"unknown name '{node.name}'", node.span)

    def _let(self, node, env, mask, path):
        env = dict(env)
        for i, (name, expr) in enumerate(node.bindings):
            env[name] = self.ev(expr, env, mask, (path, i))
        return self.ev(node.body, env, mask, (path, len(node.bindings)))

    def _lambda(self, node, env, mask, path):
        return Closure(tuple(node.params), node.body, env)

    def _call(self, node, env, mask, path):
        fn = node.fn
        if isinstance(fn, Var) and fn.name not in env and fn.name in self._defs:
            d = self._defs[fn.name]
            clo = Closure(d.params, d.body, {}, d.name)
        else:
            clo = self.ev(fn, env, mask, (path, 0))
        if not isinstance(clo, Closure):
            raise ProtoTypeError(f"cannot call {describe(clo)}: expected a function", node.span)
        args = [self.ev(a, env, mask, (path, i + 1)) for i, a in enumerate(node.args)]
        self._check_arity(clo, len(args), node)
        inner = dict(clo.env)
        inner.update(zip(clo.params, args))
        return self.ev(clo.body, inner, mask, (path, len(args) + 1))

    def _restrict(self, node, env, mask, path):
        test = self.ev(node.domain, env, mask, (path, 0))
        if isinstance(test, Closure):
            raise ProtoTypeError("a function is not a boolean test", node.domain.span)
        if isinstance(test, Field) and mask is not None and not self._hood_depth:
            raise field_test_error(node.domain.span)
        if isinstance(test, Field) or mask is None:
            # A field-valued test (an `if` inside a hood computation) or a
            # test inside a function applied over a neighbourhood selects per
            # edge: there is no set of points to restrict to, and the mux
            # that follows every restriction makes this evaluation exact.
            return self.ev(node.body, env, mask, (path, 1))
        try:
            inner = mask & truth(test)
        except ValueError:
            raise ProtoTypeError(f"a restriction test must be a boolean, not {describe(test)}",
                                 node.domain.span) from None
        return self.ev(node.body, env, inner, (path, 1))

    def _rep(self, node, env, mask, path):
        if mask is None:
            raise ProtoFormError("feedback (rep/letfed/delay) inside a function applied by a "
                                 "fold or map has no place to keep its state", node.span)
        key = path_key(path)
        init = self.ev(node.init, env, mask, (path, 0))
        self._local_only(init, node.init, "the initial value of a feedback")
        prev = self._state.get(key)
        if prev is None:
            current = init
        else:
            keep = prev[1] & mask
            if self._inp.first is not None:
                keep &= ~self._inp.first
            try:
                current = select(keep, prev[0], init, pad=True)
            except ValueError as e:
                raise ProtoTypeError(f"feedback value changed shape: {e}", node.span) from None
        inner = dict(env)
        inner[node.var] = current
        value = self.ev(node.evolve, inner, mask, (path, 1))
        self._local_only(value, node.evolve, "a feedback value")
        self._new_state[key] = (value, mask)
        return value

    def _nbr(self, node, env, mask, path):
        if mask is None:
            raise ProtoFormError("nbr inside a function applied by a fold or map", node.span)
        # The argument may itself use nbr, summaries, distance-to ...: it is a
        # local value all the same, and every inner nbr is its own node with
        # its own export (its path), so nothing is shared by accident.
        value = self.ev(node.body, env, mask, (path, 0))
        if isinstance(value, Field):
            made = field_maker(node.body)
            raise nbr_of_field_error(made if made is not None else node.body, node.body.span)
        self._local_only(value, node.body, "the argument of nbr")
        key = path_key(path)
        self._exports[key] = (value, mask)
        return self._gather(key, value, node)

    def _gather(self, key, value, node) -> Field:
        """The field of ``value``: own value on self edges, received elsewhere."""
        hood, idx = self._hood, self._self_idx
        own = take(value, self._self_src)
        got = self._inp.received(key)
        # A driver whose `received` hands out fresh arrays says so with
        # `received.fresh = True`; the self edges are then written in place.
        fresh = bool(getattr(self._inp.received, "fresh", False))
        if got is None or got[0] is None:
            vals = take(value, hood.src)
            valid = np.zeros(hood.n_edges, dtype=bool)
            fresh = True
        else:
            vals, valid = got
            valid = np.asarray(valid, dtype=bool) if fresh else np.array(valid, dtype=bool)
        try:
            vals = assign(vals, idx, own, in_place=fresh)
        except ValueError:
            raise ProtoTypeError("a neighbour's value of nbr has a different shape from this "
                                 "point's", node.span) from None
        valid[idx] = True
        # every neighbour present (the common case): the shared mask, as a
        # measure's, so that lifting it with those skips the conjunctions
        return Field(vals, self._all_valid if valid.all() else valid)

    # ------------------------------------------------------------ primitives
    def _prim(self, node, env, mask, path):
        p = self._primitive(node)
        hood = p.kind == "summary" or (p.kind == "higher" and "hood" in p.name)
        self._hood_depth += hood
        try:
            args = [self.ev(a, env, mask, (path, i)) for i, a in enumerate(node.args)]
        finally:
            self._hood_depth -= hood
        return self._kinds[p.kind](node, p, args, mask, path)

    def _primitive(self, node):
        p = self._prims.get(node.op)
        if p is None:
            p = _primitives.lookup(node.op)
            if p is None:
                raise ProtoNameError(f"unknown primitive '{node.op}'", node.span)
            if p.kind not in self._kinds:
                raise InternalError(f"primitive {p.name} has unknown kind {p.kind!r}")
            self._prims[node.op] = p
        return p

    def _pointwise(self, node, p, args, mask, path):
        self._no_closures(node, p, args)
        largs, valid = lift_args(args, self._edges)
        impl = p.impl
        if impl is None:
            if p.name != "mux":
                raise InternalError(f"primitive {p.name} has no implementation")
            impl = _mux
        if valid is None:
            return self._apply(node, p, impl, largs, mask)
        if p.name == "mux" and len(args) == 3:
            valid = mux_validity(largs[0], [a.valid if isinstance(a, Field) else None
                                            for a in args])
        return Field(self._apply(node, p, impl, largs, None, rows=self._hood.n_edges), valid)

    def _apply(self, node, p, impl, args, mask, prefix=(), rows=None):
        try:
            return _fit_rows(impl(*prefix, *args), rows or self._rows)
        except _SHAPE_ERRORS as e:
            err = e
        # A value-dependent fault (e.g. `elt` past the end) may come only
        # from garbage rows outside the domain: retry on the domain alone.
        if mask is not None and not mask.all() and mask.any():
            idx = np.flatnonzero(mask)
            try:
                sub = impl(*prefix, *(take(a, idx) for a in args))
            except _SHAPE_ERRORS:
                pass
            else:
                return scatter(_fit_rows(sub, idx.size), idx, self._rows)
        if mask is not None and not mask.any():
            return zeros_like(args[0]) if args else np.zeros(self._rows)
        kinds = ", ".join(describe(a) for a in args) or "no arguments"
        raise ProtoTypeError(f"{p.name} cannot be applied to {kinds}: {err}", node.span) from None

    def _random(self, node, p, args, mask, path):
        self._no_closures(node, p, args)
        if not args:
            args = [np.zeros(self._rows)]  # impls size their draw by a row count
        return self._apply(node, p, p.impl, args, None, prefix=(self.rng,))

    def _time(self, node, p, args, mask, path):
        if p.name == "dt":
            return self._adapt(np.array(self._inp.dt, dtype=float), node)
        if p.impl is not None:
            return self._apply(node, p, p.impl, [self._inp.dt, *args], mask)
        raise InternalError(f"time primitive {p.name} has no implementation")

    def _sensor(self, node, p, args, mask, path):
        self._no_closures(node, p, args)
        for a in args:
            self._local_only(a, node, f"the argument of {p.name}")
        if p.name == "sense" and args and isinstance(args[0], tuple):
            # the type error the compiler reports for the VM, at the same place
            raise ProtoTypeError(f"sense expects a scalar as argument 1, got "
                                 f"{describe(args[0])}", node.span)
        try:
            v = self._inp.sensors(p.name, tuple(args))
        except ChannelError as e:
            raise ProtoRuntimeError(str(e), node.span) from None
        return self._adapt(v, node)

    def _measure(self, node, p, args, mask, path):
        if self._fn_depth:
            raise ProtoFormError(f"{p.name} inside a function applied by a fold or map",
                                 node.span)
        if mask is None:
            raise ProtoFormError(f"{p.name} inside a function applied by a fold or map",
                                 node.span)
        valid = self._presence(path_key(path), mask)
        if args:
            value = self._apply(node, p, p.impl, [self._hood, *args], None,
                                rows=self._hood.n_edges)
            return Field(value, valid)
        value = self._measures.get(p.name)
        if value is None:
            value = self._apply(node, p, p.impl, [self._hood], None, rows=self._hood.n_edges)
            self._measures[p.name] = value
        return Field(value, valid)

    def _presence(self, key, mask) -> np.ndarray:
        """A measure is a place of the program like an nbr: export an empty
        value there, and a neighbour is present iff its export of this place
        arrived (it was in this measure's domain at its previous evaluation);
        the self edge always is."""
        self._exports[key] = ((), mask)
        got = self._inp.received(key)
        if got is None or got[1] is None:
            valid = np.zeros(self._hood.n_edges, dtype=bool)
        elif getattr(self._inp.received, "fresh", False):
            valid = np.asarray(got[1], dtype=bool)      # ours to write
        else:
            valid = np.array(got[1], dtype=bool)
        valid[self._self_idx] = True
        # everyone present (the common case): the shared mask, so that lifting
        # over several such fields skips the conjunctions
        return self._all_valid if valid.all() else valid

    def _summary(self, node, p, args, mask, path):
        if self._fn_depth:
            raise ProtoFormError(f"{p.name} inside a function applied by a fold or map",
                                 node.span)
        self._no_closures(node, p, args)
        f = self._summarised(args[0], mask, path)
        return self._apply(node, p, p.impl, [f.value, self._hood, f.valid, *args[1:]], None)

    def _summarised(self, v, mask, path) -> Field:
        """The field a summary takes. A local summarised is a place of the
        program with its own presence, as a measure is (§3.2): its value at
        every neighbour present there, whose empty export of it arrived."""
        if isinstance(v, Field):
            return v
        return Field(self._edges(v), self._presence(path_key(path), mask))

    def _higher(self, node, p, args, mask, path):
        fns = [self._callable(a, node) if isinstance(a, Closure) else a for a in args]
        if "hood" in p.name:
            if self._fn_depth:
                raise ProtoFormError(f"{p.name} inside a function applied by a fold or map",
                                     node.span)
            f = (self._as_field(fns[-1]) if callable(fns[-1])
                 else self._summarised(fns[-1], mask, path))
            call = [*fns[:-1], f.value, self._hood, f.valid]
        else:
            call = fns
        for a in call:
            if isinstance(a, Field):
                raise ProtoTypeError(f"{p.name} cannot take {describe(a)} here", node.span)
        return self._apply(node, p, p.impl, call, None)

    def _actuator(self, node, p, args, mask, path):
        if self._fn_depth:
            raise ProtoFormError(f"actuator {p.name} inside a function applied by a fold or "
                                 "map", node.span)
        self._no_closures(node, p, args)
        if not args:
            raise ProtoArityError(f"{p.name} needs a value", node.span)
        for a in args:
            self._local_only(a, node, f"the argument of {p.name}")
        value = args[0] if len(args) == 1 else tuple(args)
        name = p.name
        if name == "probe" and len(args) == 2:
            try:
                channel = probe_channel(args[1])
            except ChannelError as e:
                raise ProtoRuntimeError(str(e), node.span) from None
            if channel is not None:
                name, value = f"probe:{channel}", args[0]
        seq = len(self._actuations)
        self._actuations.append(Actuation(name, len(path_key(path)), seq, value, mask, p.null))
        return args[0]

    def _resolve_actuators(self) -> dict:
        return resolve_actuations(self._actuations, self._n)

    # -------------------------------------------------------------- helpers
    def _callable(self, clo: Closure, node):
        """A function value as a vectorised Python callable over any rows."""
        def fn(*vals):
            self._check_arity(clo, len(vals), node)
            saved = self._rows
            self._rows = rows(vals) or saved
            self._fn_depth += 1
            try:
                inner = dict(clo.env)
                inner.update(zip(clo.params, vals))
                out = self.ev(clo.body, inner, None, None)
            finally:
                self._fn_depth -= 1
                self._rows = saved
            if isinstance(out, (Field, Closure)):
                raise ProtoTypeError(f"a function applied by {node.op} returned "
                                     f"{describe(out)}", node.span)
            return out
        return fn

    def _adapt(self, v, node):
        """Inside a function applied over edges, a captured local value (or
        a sensor reading) is the observer's: broadcast it by ``hood.src``."""
        if not self._fn_depth or isinstance(v, Closure):
            return v
        if isinstance(v, Field):
            v = v.value
        r = rows(v)
        if r is None or r == self._rows:
            return v
        if r == self._n and self._rows == self._hood.n_edges:
            return self._edges(v)
        raise ProtoTypeError("a function applied by a fold uses a value from outside it "
                             "that does not match its rows", node.span)

    def _as_field(self, v) -> Field:
        if isinstance(v, Field):
            return v
        return Field(self._edges(v), self._all_valid)

    def _check_arity(self, clo: Closure, n: int, node):
        if n != len(clo.params):
            raise ProtoArityError(f"{clo.name} takes {len(clo.params)} argument(s), "
                                  f"given {n}", node.span)

    @staticmethod
    def _no_closures(node, p, args):
        for a in args:
            if isinstance(a, Closure):
                raise ProtoTypeError(f"{p.name} cannot take a function as an argument",
                                     node.span)

    @staticmethod
    def _local_only(v, node, what):
        if isinstance(v, Closure):
            raise ProtoTypeError(f"{what} cannot be a function", node.span)
        if isinstance(v, Field):
            raise ProtoTypeError(f"{what} cannot be {describe(v)}; summarise it with a hood "
                                 "summary first", node.span)


def _fit_rows(v, n: int):
    """A result without rows of its own (a 0-d array: only empty tuples went
    in, or constant folding) broadcast to ``n`` rows."""
    if isinstance(v, tuple):
        return tuple(_fit_rows(x, n) for x in v)
    a = np.asarray(v, dtype=float)
    if a.ndim == 0:
        return np.full(n, float(a))
    return a


def _mux(test, a, b):
    return select(truth(test), a, b)


__all__ = ["Evaluator", "path_key"]
