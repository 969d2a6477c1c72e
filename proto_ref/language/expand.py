"""Surface forms → core forms (``core.py``), keeping every surface span.

Each special form of LANGUAGE.md reduces to the nine core nodes. The
reductions, so that every engine agrees on what a surface program means:

``(if c a b)``, ``(where c a b)``
    ``(let* ((_cN c)) (mux _cN (restrict _cN a) (restrict (not _cN) b)))`` —
    each branch runs only where its test holds (the paper, Sect. 3.2.2).
``(and a b ...)``, ``(or a b ...)``
    ``(if a (and b ...) #f)``, ``(if a #t (or b ...))``: short-circuit by
    restriction. ``muxand``/``muxor`` are table primitives (both evaluated).
``(case k (key e) ... [default])``
    ``k`` bound once, then an ``if`` chain on ``(= k key)``. Keys are
    literals; a bare name key is a symbol (the stoplight's ``go``). A final
    ``(else e)``/``(default e)`` or a final non-clause form is the default;
    without one the last clause is the default.
``(select i c0 c1 ... cn)``
    ``i`` bound once, then ``(mux (= i 0) c0 (mux (= i 1) c1 ... cn))``.
``(cond (t e) ... (else e))``
    an ``if`` chain; the ``else`` (or ``default``, or ``#t``) clause is required.
``(let ((p v) ...) body)``, ``(let* ...)``
    one ``Let``; ``let`` evaluates every value in the outer scope (renaming
    through temporaries only when a later value mentions an earlier name).
    A tuple pattern ``(tup a b)`` binds a fresh ``_pN`` then ``(elt _pN i)``.
``(rep p init evolve)``
    ``Rep``; with a pattern, the state is a fresh ``_sN`` destructured
    inside ``evolve``.
``(letfed ((p init evolve) ...) body)``
    one plain variable: ``(let* ((v (rep v init evolve))) body)``; otherwise
    one ``Rep`` over a fresh ``_fN`` holding the tuple of all variables,
    whose ``evolve`` sees every variable's *previous* value (the paper,
    Sect. 3.2.3) and whose body sees the current ones.
``(delay v [init])``
    ``(let* ((_dN v)) (2nd (rep _sN (tup _dN _dN) (tup _dN (1st _sN)))))``:
    the state pairs (current, previous); the first value is v's current
    value, or ``init`` when given (then the pair starts ``(tup init init)``).
``(fold-time f init x)``  ``(rep _sN init (f _sN x))``
``(all-time x)``          ``(rep _sN #t (muxand _sN x))``
``(any-time x)``          ``(rep _sN #f (muxor _sN x))``
``(max-time x)``          ``(let* ((_tN x)) (rep _sN _tN (max _sN _tN)))``
``(min-time x)``          ``(let* ((_tN x)) (rep _sN _tN (min _sN _tN)))``
``(int-time x)``          ``(rep _sN 0 (+ _sN (* (dt) x)))``
``(once x)``              ``(rep _sN x _sN)``: x's first value, held.
``(fold-hood f base v)``  ``(fold-hood* f base (nbr v))``.
``(fold-hood-plus f p v)``  ``(fold-hood-plus* f (p (nbr v)))`` (MIT Proto's
    signature: no base, the point itself included).
``(defstruct name f1 f2 ...)``
    defines ``(name a b ...)`` = ``(tup a b ...)`` and accessors
    ``(name-f1 s)`` = ``(elt s 0)``, ...
``(apply f (tup a b))``   ``(f a b)``; the argument list must be literal.
``(id)``                  ``(mid)``; ``(id x)`` is ``x``.
``inf -inf nan e pi``, ``(inf) (pi) (e)``  literals; ``#t``/``#f`` are 1/0.

A primitive or def named where a value is expected (``(fold + 0 t)``)
becomes a lambda calling it (eta-expansion), so function values in the core
are always ``Lambda`` nodes or variables.

Fresh names (``_c1``, ``_s2`` ...) are valid Proto identifiers and are
numbered per top-level form, so printing and re-reading a program gives it
back unchanged.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field

from . import primitives
from .core import (Call, Def, Lambda, Let, Lit, Nbr, Prim, Rep, Restrict, Symbol, Var,
                   children)
from .errors import ProtoArityError, ProtoFormError, ProtoNameError, ProtoTypeError, Span
from .reader import Atom, ListForm

CONSTANTS = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan, "e": math.e, "pi": math.pi}
TUPLE_HEADS = ("tup", "tuple")


# ---------------------------------------------------------------------------
# What a name can denote while expanding.

@dataclass
class Effects:
    """What an expanded piece of code does that callers must know about."""

    uses_nbr: bool = False
    calls: set = field(default_factory=set)  # names of defs called


@dataclass(frozen=True)
class ValueVar:
    """A local bound to a value (let, rep, letfed, pattern)."""


@dataclass(frozen=True)
class ParamVar:
    """A def or lambda parameter: a value, or a function passed in."""


@dataclass(frozen=True)
class LambdaVar:
    """A local bound to a lambda: its arity and effects are known."""

    nparams: int
    effects: Effects


@dataclass
class DefInfo:
    """A top-level definition: its header is known before its body is expanded,
    so a def may call one defined later in its file."""

    name: str
    params: tuple
    span: Span
    body_forms: tuple = ()
    core: Def | None = None
    effects: Effects = field(default_factory=Effects)
    # (callee, span) of def calls inside an nbr that the loader should refuse:
    # none since nbr may share a local computed with nbr (kept for its interface)


def _fail(kind, message, span, hint=None):
    raise kind(message, span, hint=hint)


def _form_error(form, message, hint=None):
    raise ProtoFormError(message, form.span, hint=hint)


def canon(name: str) -> str:
    """The canonical table name of a primitive the expander generates."""
    p = primitives.lookup(name)
    return p.name if p is not None else name


def _plural(n: int, word: str = "argument") -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _name_of(form) -> str | None:
    return form.value if isinstance(form, Atom) and form.is_name else None


def field_maker(e):
    """The sub-expression that makes ``e`` a neighbourhood field when that is
    evident from its form (an ``nbr``, a measure, a pointwise operator or a
    binding over one), else None. Fields reached through variables and calls
    are found by the evaluators and the type checker instead."""
    while True:
        if isinstance(e, Nbr):
            return e
        if isinstance(e, (Let, Restrict)):
            e = e.body
            continue
        if isinstance(e, Prim):
            p = primitives.lookup(e.op)
            if p is not None and p.kind == "measure":
                return e
            if p is not None and p.kind in ("pointwise", "random"):
                for a in e.args:
                    inner = field_maker(a)
                    if inner is not None:
                        return inner
        return None


def field_test_error(span) -> ProtoTypeError:
    """A restriction test that is a neighbourhood field outside any hood
    computation: there it would have to restrict points, and it cannot."""
    return ProtoTypeError(
        "this test is a neighbourhood field outside any hood computation: it selects "
        "per neighbour, so it must sit inside a summary (min-hood, int-hood, any-hood ...)",
        span, hint="move the if into the summary's argument, or summarise the test first")


def nbr_of_field_error(made, span) -> ProtoTypeError:
    """The one message for an ``nbr`` whose argument is a neighbourhood field."""
    from .core import to_proto

    text = made if isinstance(made, str) else to_proto(made)
    if len(text) > 40:
        text = text[:37] + "..."
    return ProtoTypeError(
        f"the argument of nbr is a neighbourhood field, {text}; nbr shares a local value",
        span, hint="summarise the field first (e.g. with min-hood), then share the result")


# ---------------------------------------------------------------------------

class Expander:
    """Expands the forms of one program (its file and every library file).

    ``defs`` is the one namespace of top-level definitions; ``on_unknown``
    (from the loader) is asked to make an unknown name defined, by loading
    ``name.proto``, and returns the def name it now denotes, or None.
    """

    def __init__(self, defs: dict | None = None, on_unknown=None):
        self.defs: dict[str, DefInfo] = defs if defs is not None else {}
        self.on_unknown = on_unknown
        self._counter = 0
        self._recorders: list[Effects] = []
        # effects of each Lambda made, so a let-bound lambda called inside an
        # nbr is checked like a def (keyed by node identity while expanding)
        self._lambda_effects: dict[int, Effects] = {}
        self.specials = _SPECIALS

    # -- top level ----------------------------------------------------------

    def declare(self, forms) -> list:
        """Register the def headers among ``forms``; return the other forms."""
        rest = []
        for form in forms:
            head = form.head_name() if isinstance(form, ListForm) else None
            if head == "def":
                self._add_def(self._def_header(form))
            elif head == "defstruct":
                for info in self._defstruct(form):
                    self._add_def(info)
            else:
                rest.append(form)
        return rest

    def _add_def(self, info: DefInfo) -> None:
        old = self.defs.get(info.name)
        if old is not None:
            _fail(ProtoFormError, f"'{info.name}' is defined twice (first at {old.span})",
                  info.span, hint="rename one of the definitions")
        self.defs[info.name] = info

    def expand_def(self, info: DefInfo) -> Def:
        if info.core is not None:
            return info.core
        self._counter = 0
        scope = {p: ParamVar() for p in info.params}
        self._recorders = [info.effects]
        body = self._body(info.body_forms, scope, info.span)
        info.core = Def(info.name, info.params, body, span=info.span)
        return info.core

    def expand_main(self, form) -> tuple:
        """Expand a non-definition top-level form: (core, effects)."""
        effects = Effects()
        self._counter = 0
        self._recorders = [effects]
        return self.expand(form, {}), effects

    def fresh(self, prefix: str) -> str:
        self._counter += 1
        return f"_{prefix}{self._counter}"

    # -- expressions ----------------------------------------------------------

    def expand(self, form, scope: dict):
        if isinstance(form, Atom):
            return self._atom(form, scope)
        if not form.items:
            _form_error(form, "empty form () is not an expression",
                        hint="an empty tuple is written (tup)")
        head = form.items[0]
        if isinstance(head, ListForm):
            return self._call_expr(form, scope)
        name = _name_of(head)
        if name is None:
            _form_error(form, f"{head} is not a function and cannot be applied")
        return self._named_call(name, form, scope)

    def _atom(self, a: Atom, scope):
        if a.kind == "number":
            return Lit(float(a.value), span=a.span)
        if a.kind == "bool":
            return Lit(1.0 if a.value else 0.0, span=a.span)
        name = a.value
        if name in scope:
            return Var(name, span=a.span)
        if name in CONSTANTS:
            return Lit(CONSTANTS[name], span=a.span)
        if name in self.specials:
            _fail(ProtoFormError, f"'{name}' is a special form, not a value", a.span,
                  hint=f"write ({name} ...)" + (
                      "; as a function value use muxand/muxor" if name in ("and", "or") else ""))
        target = self._resolve_global(name, a.span, scope)
        if isinstance(target, DefInfo):
            self._note_call(target.name, a.span)
            params = tuple(self.fresh("a") for _ in target.params)
            lam = Lambda(params, Call(Var(target.name, span=a.span),
                                      tuple(Var(p, span=a.span) for p in params),
                                      span=a.span), span=a.span)
            self._lambda_effects[id(lam)] = Effects(calls={target.name})
            return lam
        p = target
        n = p.min_args if p.max_args == p.min_args else max(p.min_args, 2)
        params = tuple(self.fresh("a") for _ in range(n))
        return Lambda(params, Prim(p.name, tuple(Var(x, span=a.span) for x in params),
                                   span=a.span), span=a.span)

    def _resolve_global(self, name: str, span: Span, scope):
        """A def (DefInfo) or primitive a free name denotes; loads library files."""
        info = self.defs.get(name)
        if info is not None:
            return info
        p = primitives.lookup(name)
        if p is not None:
            return p
        if self.on_unknown is not None:
            found = self.on_unknown(name, span)
            if found is not None:
                return self.defs[found]
        raise self._unknown(name, span, scope)

    def _unknown(self, name: str, span: Span, scope) -> ProtoNameError:
        known = set(scope) | set(self.defs) | set(primitives.all_names()) \
            | set(self.specials) | set(CONSTANTS)
        near = difflib.get_close_matches(name, sorted(known), n=3, cutoff=0.6)
        hint = ("did you mean " + ", ".join(near) + "?") if near else None
        where = " (searched for " + name + ".proto on the search path)" \
            if self.on_unknown is not None else ""
        return ProtoNameError(f"unknown name '{name}'{where}", span, hint=hint)

    def _named_call(self, name: str, form: ListForm, scope):
        args = form.items[1:]
        binding = scope.get(name)
        if binding is not None:
            return self._local_call(name, binding, form, scope)
        special = self.specials.get(name)
        if special is not None:
            return special(self, form, scope)
        if name in CONSTANTS and name != "-inf":
            if args:
                _fail(ProtoArityError, f"{name} expects 0 arguments, got {len(args)}",
                      form.span)
            return Lit(CONSTANTS[name], span=form.span)
        target = self._resolve_global(name, form.items[0].span, scope)
        cargs = tuple(self.expand(a, scope) for a in args)
        return self._apply_global(target, cargs, form)

    def _apply_global(self, target, cargs: tuple, form):
        if isinstance(target, DefInfo):
            self._check_arity(target.name, len(target.params), len(target.params),
                              len(cargs), form, "function")
            self._note_call(target.name, form.span)
            return Call(Var(target.name, span=form.items[0].span), cargs, span=form.span)
        p = target
        if not p.accepts(len(cargs)):
            _fail(ProtoArityError, f"{p.name} expects {p.arity_text()} "
                  f"argument{'' if p.arity_text() == '1' else 's'}, got {len(cargs)}",
                  form.span, hint=f"{p.name}: {p.signature}")
        return Prim(p.name, cargs, span=form.span)

    def _check_arity(self, name, lo, hi, got, form, what):
        if not (lo <= got <= hi):
            _fail(ProtoArityError,
                  f"{what} '{name}' expects {_plural(lo)}, got {got}", form.span)

    def _local_call(self, name, binding, form, scope):
        cargs = tuple(self.expand(a, scope) for a in form.items[1:])
        if isinstance(binding, LambdaVar):
            self._check_arity(name, binding.nparams, binding.nparams, len(cargs), form,
                              "function")
            self._note_effects(binding.effects, form.span, name)
        return Call(Var(name, span=form.items[0].span), cargs, span=form.span)

    def _call_expr(self, form, scope):
        fn = self.expand(form.items[0], scope)
        cargs = tuple(self.expand(a, scope) for a in form.items[1:])
        if not isinstance(fn, Lambda):
            _form_error(form, "only a function can be applied; this head is not a fun")
        self._check_arity("fun", len(fn.params), len(fn.params), len(cargs), form,
                          "function")
        return Call(fn, cargs, span=form.span)

    def apply_fn(self, fn_form, cargs: tuple, form, scope):
        """Apply the function ``fn_form`` denotes to already expanded arguments,
        without eta-expanding a named primitive or def (used by fold-time)."""
        name = _name_of(fn_form)
        if name is not None and name not in scope and name not in self.specials:
            target = self._resolve_global(name, fn_form.span, scope)
            call = ListForm((fn_form,), form.span)
            return self._apply_global(target, cargs, call)
        if name is not None and name in scope:
            binding = scope[name]
            if isinstance(binding, LambdaVar):
                self._check_arity(name, binding.nparams, binding.nparams, len(cargs), form,
                                  "function")
                self._note_effects(binding.effects, form.span, name)
            return Call(Var(name, span=fn_form.span), cargs, span=form.span)
        fn = self.expand(fn_form, scope)
        if isinstance(fn, Lambda):
            self._check_arity("fun", len(fn.params), len(fn.params), len(cargs), form,
                              "function")
        return Call(fn, cargs, span=form.span)

    # -- effects: nbr nesting and the call graph --------------------------------

    def _note_nbr(self, span: Span, via: str | None = None):
        # An nbr inside the argument of another nbr is allowed: that argument
        # is still a local value, and each inner nbr is its own export
        # (SEMANTICS-MODEL.md). Only a field-valued argument is an error.
        for r in self._recorders:
            r.uses_nbr = True

    def _note_call(self, defname: str, span: Span):
        for r in self._recorders:
            r.calls.add(defname)

    def _note_effects(self, eff: Effects, span: Span, name: str):
        if eff.uses_nbr:
            self._note_nbr(span, via=name)
        for c in eff.calls:
            self._note_call(c, span)

    def nbr(self, body_form, scope, span):
        self._note_nbr(span)
        body = self.expand(body_form, scope)
        made = field_maker(body)
        if made is not None:
            raise nbr_of_field_error(made, body.span)
        return Nbr(body, span=span)

    # -- shared pieces of the special forms ---------------------------------------

    def _body(self, forms, scope, span):
        if not forms:
            raise ProtoFormError("a body needs at least one expression", span)
        cores = tuple(self.expand(f, scope) for f in forms)
        if len(cores) == 1:
            return cores[0]
        return Prim(canon("all"), cores, span=span)

    def if_core(self, test, then, other, span, g=None):
        """``g`` is the test's fresh name, taken before the branches are expanded
        so that names number outer forms first."""
        g = g or self.fresh("c")
        gv = Var(g, span=span)
        return Let(((g, test),), Prim(canon("mux"), (
            gv,
            Restrict(gv, then, span=span),
            Restrict(Prim(canon("not"), (gv,), span=span), other, span=span),
        ), span=span), span=span)

    def lambda_core(self, params, body_forms, scope, span):
        inner = {**scope, **{p: ParamVar() for p in params}}
        eff = Effects()
        self._recorders.append(eff)
        try:
            body = self._body(body_forms, inner, span)
        finally:
            self._recorders.pop()
        lam = Lambda(tuple(params), body, span=span)
        self._lambda_effects[id(lam)] = eff
        return lam, eff

    def _binding_for(self, value, scope):
        if isinstance(value, Lambda):
            return LambdaVar(len(value.params), self._lambda_effects.get(id(value), Effects()))
        if isinstance(value, Var) and isinstance(scope.get(value.name), LambdaVar):
            return scope[value.name]
        return ValueVar()

    def bind_pattern(self, pat, value, span, out: list, scope: dict) -> dict:
        """Append (name, core) bindings of ``pat`` to ``out``; return the scope."""
        name = _name_of(pat)
        if name is not None:
            out.append((name, value))
            return {**scope, name: self._binding_for(value, scope)}
        if isinstance(value, Var):  # already a name: destructure it directly
            t = value.name
        else:
            t = self.fresh("p")
            out.append((t, value))
            scope = {**scope, t: ValueVar()}
        for i, sub in enumerate(pat.items[1:]):
            elt = Prim(canon("elt"), (Var(t, span=pat.span), Lit(float(i), span=pat.span)),
                       span=pat.span)
            scope = self.bind_pattern(sub, elt, span, out, scope)
        return scope

    def _def_header(self, form: ListForm) -> DefInfo:
        shape = "def expects (def name (param ...) body ...)"
        items = form.items
        if len(items) < 4 or _name_of(items[1]) is None or not isinstance(items[2], ListForm):
            _form_error(form, shape)
        params = _param_names(items[2], shape)
        return DefInfo(items[1].value, params, form.span, tuple(items[3:]))

    def _defstruct(self, form: ListForm) -> list:
        shape = "defstruct expects (defstruct name field ...)"
        items = form.items
        names = [_name_of(i) for i in items[1:]]
        if len(items) < 2 or any(n is None for n in names):
            _form_error(form, shape)
        sname, fields = names[0], tuple(names[1:])
        if len(set(fields)) != len(fields):
            _form_error(form, "defstruct field names must be distinct")
        sp = form.span
        out = [DefInfo(sname, fields, sp, core=Def(sname, fields, Prim(
            canon("tup"), tuple(Var(f, span=sp) for f in fields), span=sp), span=sp))]
        for i, f in enumerate(fields):
            acc = f"{sname}-{f}"
            body = Prim(canon("elt"), (Var("s", span=sp), Lit(float(i), span=sp)), span=sp)
            out.append(DefInfo(acc, ("s",), sp, core=Def(acc, ("s",), body, span=sp)))
        return out




def _param_names(lst: ListForm, shape: str) -> tuple:
    names = tuple(_name_of(p) for p in lst.items)
    if any(n is None for n in names):
        _form_error(lst, shape, hint="parameters are plain names")
    if len(set(names)) != len(names):
        _form_error(lst, "parameter names must be distinct")
    return names


def free_vars(e) -> set:
    """Names a core expression refers to without binding them."""
    if isinstance(e, Var):
        return {e.name}
    if isinstance(e, Let):
        out, bound = set(), set()
        for n, x in e.bindings:
            out |= free_vars(x) - bound
            bound.add(n)
        return out | (free_vars(e.body) - bound)
    if isinstance(e, Lambda):
        return free_vars(e.body) - set(e.params)
    if isinstance(e, Rep):
        return free_vars(e.init) | (free_vars(e.evolve) - {e.var})
    out = set()
    for c in children(e):
        out |= free_vars(c)
    return out


# ---------------------------------------------------------------------------
# The special forms: one small function each, (expander, form, scope) -> core.

def _need(form, n_min, n_max, shape):
    n = len(form.items) - 1
    if n < n_min or (n_max is not None and n > n_max):
        _form_error(form, shape)


def _is_pattern(f) -> bool:
    if _name_of(f) is not None:
        return True
    return (isinstance(f, ListForm) and len(f.items) >= 1
            and _name_of(f.items[0]) in TUPLE_HEADS
            and all(_is_pattern(x) for x in f.items[1:]))


def sf_if(x: Expander, form, scope):
    name = form.head_name()
    _need(form, 3, 3, f"{name} expects ({name} test then else)")
    g = x.fresh("c")
    test, a, b = (x.expand(f, scope) for f in form.items[1:])
    return x.if_core(test, a, b, form.span, g)


def sf_and(x: Expander, form, scope):
    return _andor(x, form.items[1:], scope, form.span, form.head_name() == "and")


def _andor(x, forms, scope, span, is_and):
    """Right-nested ifs, built by a loop so long argument lists stay shallow
    here (the loader bounds the depth of the result)."""
    if not forms:
        return Lit(1.0 if is_and else 0.0, span=span)
    names = [x.fresh("c") for _ in forms[:-1]]
    parts = [x.expand(f, scope) for f in forms]
    result = parts[-1]
    for g, test in zip(reversed(names), reversed(parts[:-1])):
        lit = Lit(0.0 if is_and else 1.0, span=span)
        result = (x.if_core(test, result, lit, span, g) if is_and
                  else x.if_core(test, lit, result, span, g))
    return result


def sf_restrict(x, form, scope):
    _need(form, 2, 2, "restrict expects (restrict domain body)")
    return Restrict(x.expand(form.items[1], scope), x.expand(form.items[2], scope),
                    span=form.span)


def sf_nbr(x, form, scope):
    _need(form, 1, 1, "nbr expects (nbr expression)")
    return x.nbr(form.items[1], scope, form.span)


def sf_quote(x, form, scope):
    _need(form, 1, 1, "quote expects (quote name)")
    return Lit(_constant(form.items[1]), span=form.span)


def _constant(f):
    if isinstance(f, Atom):
        if f.kind == "name":
            return Symbol(f.value)
        return 1.0 if f.value is True else 0.0 if f.value is False else float(f.value)
    if f.head_name() == "quote" and len(f.items) == 2:
        return _constant(f.items[1])
    return tuple(_constant(i) for i in f.items)


def sf_id(x, form, scope):
    _need(form, 0, 1, "id expects (id) for the device id or (id x) for x itself")
    if len(form.items) == 1:
        return Prim(canon("mid"), (), span=form.span)
    return x.expand(form.items[1], scope)


def sf_fun(x, form, scope):
    shape = f"{form.head_name()} expects ({form.head_name()} (param ...) body ...)"
    if len(form.items) < 3 or not isinstance(form.items[1], ListForm):
        _form_error(form, shape)
    params = _param_names(form.items[1], shape)
    lam, _ = x.lambda_core(params, form.items[2:], scope, form.span)
    return lam


def _let_bindings(form, what):
    shape = f"{what} expects ((name value) ...) then a body"
    if len(form.items) < 3 or not isinstance(form.items[1], ListForm):
        _form_error(form, shape)
    for b in form.items[1].items:
        if not (isinstance(b, ListForm) and len(b.items) == 2 and _is_pattern(b.items[0])):
            raise ProtoFormError(shape, b.span,
                                 hint="each binding is (name value) or ((tup a b) value)")
    return [b.items for b in form.items[1].items]


def sf_let_star(x, form, scope):
    out: list = []
    for pat, val in _let_bindings(form, "let*"):
        scope = x.bind_pattern(pat, x.expand(val, scope), form.span, out, scope)
    return _let(out, x._body(form.items[2:], scope, form.span), form.span)


def sf_let(x, form, scope):
    pairs = _let_bindings(form, "let")
    values = [x.expand(v, scope) for _, v in pairs]
    out: list = []
    inner = dict(scope)
    bound: set = set()
    clash = any(free_vars(v) & _pattern_names(pairs[i - 1][0]) for i, v in enumerate(values)
                if i > 0) or _later_mentions(pairs, values)
    if clash:  # evaluate every value before binding any name
        temps = []
        for v in values:
            t = x.fresh("v")
            out.append((t, v))
            temps.append(Var(t, span=form.span))
        values = temps
    for (pat, _), v in zip(pairs, values):
        inner = x.bind_pattern(pat, v, form.span, out, inner)
        bound |= _pattern_names(pat)
    return _let(out, x._body(form.items[2:], inner, form.span), form.span)


def _later_mentions(pairs, values) -> bool:
    seen: set = set()
    for (pat, _), v in zip(pairs, values):
        if free_vars(v) & seen:
            return True
        seen |= _pattern_names(pat)
    return False


def _pattern_names(pat) -> set:
    n = _name_of(pat)
    if n is not None:
        return {n}
    out = set()
    for p in pat.items[1:]:
        out |= _pattern_names(p)
    return out


def _let(bindings, body, span):
    return Let(tuple(bindings), body, span=span) if bindings else body


def sf_rep(x, form, scope):
    _need(form, 3, 3, "rep expects (rep name init evolve)")
    pat, init_f, evolve_f = form.items[1:]
    if not _is_pattern(pat):
        _form_error(form, "rep expects (rep name init evolve)",
                    hint="the variable is a name or a pattern (tup a b)")
    name = _name_of(pat)
    if name is not None:
        init = x.expand(init_f, scope)
        return Rep(name, init, x.expand(evolve_f, {**scope, name: ValueVar()}), span=form.span)
    s = x.fresh("s")
    init = x.expand(init_f, scope)
    out: list = []
    inner = x.bind_pattern(pat, Var(s, span=form.span), form.span, out, {**scope, s: ValueVar()})
    evolve = Let(tuple(out), x.expand(evolve_f, inner), span=form.span)
    return Rep(s, init, evolve, span=form.span)


def sf_letfed(x, form, scope):
    shape = "letfed expects ((name init evolve) ...) then a body"
    if len(form.items) < 3 or not isinstance(form.items[1], ListForm) or not form.items[1].items:
        _form_error(form, shape)
    decls = form.items[1].items
    for d in decls:
        if not (isinstance(d, ListForm) and len(d.items) == 3 and _is_pattern(d.items[0])):
            raise ProtoFormError(shape, d.span, hint="each variable is (name init evolve)")
    span = form.span
    single = len(decls) == 1 and _name_of(decls[0].items[0]) is not None
    s = None if single else x.fresh("f")
    inits = [x.expand(d.items[1], scope) for d in decls]
    if single:
        v = decls[0].items[0].value
        inner = {**scope, v: ValueVar()}
        rep = Rep(v, inits[0], x.expand(decls[0].items[2], inner), span=span)
        return Let(((v, rep),), x._body(form.items[2:], inner, span), span=span)
    sv = Var(s, span=span)
    pat_bind: list = []
    inner = {**scope, s: ValueVar()}
    if len(decls) == 1:
        inner = x.bind_pattern(decls[0].items[0], sv, span, pat_bind, inner)
        init = inits[0]
    else:
        for i, d in enumerate(decls):
            el = Prim(canon("elt"), (sv, Lit(float(i), span=span)), span=span)
            inner = x.bind_pattern(d.items[0], el, span, pat_bind, inner)
        init = Prim(canon("tup"), tuple(inits), span=span)
    evolves = [x.expand(d.items[2], inner) for d in decls]
    new = evolves[0] if len(decls) == 1 else Prim(canon("tup"), tuple(evolves), span=span)
    rep = Rep(s, init, Let(tuple(pat_bind), new, span=span), span=span)
    body = x._body(form.items[2:], inner, span)
    return Let(((s, rep), *pat_bind), body, span=span)


def _pair_delay(x, value, init, span, s):
    sv = Var(s, span=span)
    first = Prim(canon("1st"), (sv,), span=span)
    rep = Rep(s, Prim(canon("tup"), (init, init), span=span),
              Prim(canon("tup"), (value, first), span=span), span=span)
    return Prim(canon("2nd"), (rep,), span=span)


def sf_delay(x, form, scope):
    _need(form, 1, 2, "delay expects (delay value) or (delay value init)")
    span = form.span
    d = x.fresh("d")
    i = x.fresh("i") if len(form.items) == 3 else None
    s = x.fresh("s")
    binds = [(d, x.expand(form.items[1], scope))]
    dv = Var(d, span=span)
    init = dv
    if i is not None:
        binds.append((i, x.expand(form.items[2], scope)))
        init = Var(i, span=span)
    return Let(tuple(binds), _pair_delay(x, dv, init, span, s), span=span)


def _time_form(init_of, evolve_of, bind_value=False):
    """A one-argument Rep-based form; ``init_of(v, span)``/``evolve_of(s, v, span)``
    build its init and evolve from the value (bound once when ``bind_value``)."""
    def handler(x, form, scope):
        name = form.head_name()
        _need(form, 1, 1, f"{name} expects ({name} value)")
        span = form.span
        t = x.fresh("t") if bind_value else None
        s = x.fresh("s")
        sv = Var(s, span=span)
        value = x.expand(form.items[1], scope)
        if not bind_value:
            return Rep(s, init_of(value, span), evolve_of(sv, value, span), span=span)
        tv = Var(t, span=span)
        rep = Rep(s, init_of(tv, span), evolve_of(sv, tv, span), span=span)
        return Let(((t, value),), rep, span=span)
    return handler


def _lit(v):
    return lambda _, span: Lit(v, span=span)


def _same(v, span):
    return v


def _p(op, *args, span):
    return Prim(canon(op), args, span=span)


sf_all_time = _time_form(_lit(1.0), lambda s, v, sp: _p("muxand", s, v, span=sp))
sf_any_time = _time_form(_lit(0.0), lambda s, v, sp: _p("muxor", s, v, span=sp))
sf_max_time = _time_form(_same, lambda s, v, sp: _p("max", s, v, span=sp), True)
sf_min_time = _time_form(_same, lambda s, v, sp: _p("min", s, v, span=sp), True)
sf_int_time = _time_form(_lit(0.0), lambda s, v, sp: _p(
    "+", s, _p("*", _p("dt", span=sp), v, span=sp), span=sp))
sf_once = _time_form(_same, lambda s, v, sp: s)


def sf_fold_time(x, form, scope):
    _need(form, 3, 3, "fold-time expects (fold-time function init value)")
    span = form.span
    s = x.fresh("s")
    init = x.expand(form.items[2], scope)
    value = x.expand(form.items[3], scope)  # s is named first: outer forms first
    evolve = x.apply_fn(form.items[1], (Var(s, span=span), value), form, scope)
    return Rep(s, init, evolve, span=span)


def _fold_hood(star):
    def handler(x, form, scope):
        name = form.head_name()
        _need(form, 3, 3, f"{name} expects ({name} function base value)")
        fn = x.expand(form.items[1], scope)
        base = x.expand(form.items[2], scope)
        field_ = x.nbr(form.items[3], scope, form.span)
        return Prim(canon(star), (fn, base, field_), span=form.span)
    return handler


def sf_fold_hood_plus(x, form, scope):
    """MIT Proto's ``(fold-hood-plus folder processor value)``: share
    ``value``, apply ``processor`` to each neighbour's value, fold the
    results with ``folder`` from the first one (no base, the point itself
    included): ``(fold-hood-plus* folder (processor (nbr value)))``."""
    _need(form, 3, 3, "fold-hood-plus expects (fold-hood-plus folder processor value)")
    fn = x.expand(form.items[1], scope)
    field_ = x.nbr(form.items[3], scope, form.span)
    processed = x.apply_fn(form.items[2], (field_,), form, scope)
    return Prim(canon("fold-hood-plus*"), (fn, processed), span=form.span)


def sf_case(x, form, scope):
    if len(form.items) < 3:
        _form_error(form, "case expects (case key (literal expr) ... [default])")
    span = form.span
    k = x.fresh("k")
    kv = Var(k, span=span)
    clauses, default = _case_clauses(x, form.items[2:], scope)
    if default is None:
        default = clauses.pop()[1]
    names = [x.fresh("c") for _ in clauses]
    key = x.expand(form.items[1], scope)
    inner = {**scope, k: ValueVar()}
    branches = [x.expand(expr, inner) for _, expr in clauses]
    result = x.expand(default, inner)
    for (keys, _), g, branch in reversed(list(zip(clauses, names, branches))):
        tests = [Prim(canon("="), (kv, Lit(c, span=span)), span=span) for c in keys]
        test = tests[0] if len(tests) == 1 else Prim(canon("muxor"), tuple(tests), span=span)
        result = x.if_core(test, branch, result, span, g)
    return Let(((k, key),), result, span=span)


def _case_clauses(x, items, scope):
    clauses, default = [], None
    for i, c in enumerate(items):
        last = i == len(items) - 1
        if last and not _looks_like_clause(x, c, scope):
            default = c
            break
        if not (isinstance(c, ListForm) and len(c.items) == 2):
            raise ProtoFormError("case clause expects (literal expression)", c.span)
        key, expr = c.items
        if _name_of(key) in ("else", "default"):
            if not last:
                raise ProtoFormError(f"({key} ...) must be the last case clause", c.span)
            default = expr
            break
        clauses.append((_case_keys(key), expr))
    if not clauses:
        raise ProtoFormError("case needs at least one (literal expression) clause",
                             items[0].span)
    return clauses, default


def _looks_like_clause(x, c, scope) -> bool:
    """A final list is a clause unless its head names a function (then it is
    the default expression, e.g. ``(tup 0 0)``)."""
    if not (isinstance(c, ListForm) and c.items):
        return False
    head = _name_of(c.items[0])
    if head is None or head in ("else", "default"):
        return True  # a literal key, a list of keys, or else
    callable_ = (head in scope or head in x.specials or head in x.defs
                 or head in CONSTANTS or primitives.lookup(head) is not None)
    return not callable_


def _case_keys(key) -> list:
    if isinstance(key, ListForm) and key.head_name() != "quote":
        return [_constant(k) for k in key.items]
    return [_constant(key)]


def sf_select(x, form, scope):
    if len(form.items) < 3:
        _form_error(form, "select expects (select index choice0 choice1 ...)")
    span = form.span
    i = x.fresh("k")
    iv = Var(i, span=span)
    index = x.expand(form.items[1], scope)  # named before expanding: outer first
    inner = {**scope, i: ValueVar()}
    choices = [x.expand(c, inner) for c in form.items[2:]]
    result = choices[-1]
    for n in range(len(choices) - 2, -1, -1):
        test = Prim(canon("="), (iv, Lit(float(n), span=span)), span=span)
        result = Prim(canon("mux"), (test, choices[n], result), span=span)
    return Let(((i, index),), result, span=span)


def sf_cond(x, form, scope):
    shape = "cond expects (cond (test expr) ... (else expr))"
    clauses = form.items[1:]
    if not clauses:
        _form_error(form, shape)
    for c in clauses:
        if not (isinstance(c, ListForm) and len(c.items) >= 2):
            raise ProtoFormError(shape, c.span)
    last = clauses[-1]
    lt = last.items[0]
    if not (_name_of(lt) in ("else", "default") or (isinstance(lt, Atom) and lt.value is True)):
        raise ProtoFormError("cond needs a final (else expr) clause", last.span,
                             hint="every point needs a value: add (else ...)")
    parts = []
    for c in clauses[:-1]:
        g = x.fresh("c")
        parts.append((g, x.expand(c.items[0], scope), x._body(c.items[1:], scope, c.span), c))
    result = x._body(last.items[1:], scope, last.span)
    for g, test, body, c in reversed(parts):
        result = x.if_core(test, body, result, c.span, g)
    return result


def sf_apply(x, form, scope):
    _need(form, 2, 2, "apply expects (apply function (tup arg ...))")
    fn_f, args_f = form.items[1:]
    if not (isinstance(args_f, ListForm) and args_f.head_name() in TUPLE_HEADS):
        raise ProtoFormError("apply needs a literal argument list (tup arg ...)", args_f.span,
                             hint="the compiler must know the number of arguments")
    return x.expand(ListForm((fn_f, *args_f.items[1:]), form.span), scope)


def sf_toplevel_only(x, form, scope):
    _form_error(form, f"{form.head_name()} is only allowed at the top level of a file")


_SPECIALS = {
    "if": sf_if, "where": sf_if,
    "and": sf_and, "or": sf_and,
    "case": sf_case, "select": sf_select, "cond": sf_cond,
    "let": sf_let, "let*": sf_let_star, "letfed": sf_letfed, "rep": sf_rep,
    "fun": sf_fun, "lambda": sf_fun,
    "delay": sf_delay, "fold-time": sf_fold_time, "all-time": sf_all_time,
    "any-time": sf_any_time, "max-time": sf_max_time, "min-time": sf_min_time,
    "int-time": sf_int_time, "once": sf_once,
    "fold-hood": _fold_hood("fold-hood*"), "fold-hood-plus": sf_fold_hood_plus,
    "nbr": sf_nbr, "restrict": sf_restrict, "quote": sf_quote, "id": sf_id,
    "apply": sf_apply, "def": sf_toplevel_only, "defstruct": sf_toplevel_only,
}

SPECIAL_FORMS = tuple(sorted(_SPECIALS))
