"""THE golden-program runner: every ``tests/programs/**/*.proto``.

A golden program carries its expectation in header comments (the leading
``;`` lines of the file; other comment lines there are free text):

``; error: LINE:COL: substring``
    loading the file raises a ``ProtoError`` at LINE:COL whose message (or
    hint) contains the substring;
``; expect-core: <proto text>``
    the expanded main expression equals the expansion of that text;
``; expect: <value>`` or ``; expect-each: [v0, v1, ...]``
    running the program gives that value at every device (or v_i at device
    i) in the final round, within 1e-9, on every available engine. The run
    is shaped by ``; devices: N`` (default 1, or the number of positions),
    ``; rounds: R`` (default 1), ``; seed: S``, ``; radius: X`` and
    ``; positions: [[x, y], ...]`` and ``; platform: NAME`` (default
    ``ideal``: synchronous, lossless, exact — the platform on which every
    engine must equal the reference exactly; the ``sim`` platform's random
    clock phases would make round-exact expectations meaningless).

Values are Proto literals (``3``, ``-2.5``, ``inf``, ``#t``, ``'stop``,
``(tup 1 2)``) or JSON lists (``[2, 2]``, where ``inf``/``-inf``/``nan`` may
be written bare). Booleans are 1/0.
"""

from __future__ import annotations

import importlib
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import pytest

PROGRAMS = Path(__file__).resolve().parent / "programs"
GOLDEN_FILES = sorted(PROGRAMS.rglob("*.proto"))
DEFAULT_ENGINES = ("reference", "vm")
TOLERANCE = 1e-9

_HEADER = re.compile(r"^;+\s*([a-z][a-z-]*)\s*:\s*(.*?)\s*$")
_KEYS = {"error", "expect-core", "expect", "expect-each", "devices", "rounds",
         "seed", "radius", "positions", "platform"}
DEFAULT_PLATFORM = "ideal"


@dataclass
class Golden:
    path: Path
    keys: dict = field(default_factory=dict)

    @property
    def kind(self) -> str:
        for k in ("error", "expect-core", "expect", "expect-each"):
            if k in self.keys:
                return k
        return "none"


def read_header(path: Path) -> Golden:
    """The expectation keys of the leading comment block of a golden file."""
    g = Golden(path)
    for line in path.read_text(encoding="utf-8").splitlines():
        s = line.strip()
        if not s:
            continue
        if not s.startswith(";"):
            break
        m = _HEADER.match(s)
        if m and m.group(1) in _KEYS:
            assert m.group(1) not in g.keys, f"{path}: key {m.group(1)} given twice"
            g.keys[m.group(1)] = m.group(2)
    return g


# ---------------------------------------------------------------------------
# Expected values

def parse_value(text: str):
    """An expected value: float, bool (as float), Symbol, or nested list.

    A bracketed list may hold any Proto literal (``[#t, inf, 'go]``): it is
    read as the tuple ``(tup ...)`` it spells.
    """
    from proto_ref.language.reader import read

    text = text.strip()
    if text.startswith("["):
        text = text.replace("[", "(tup ").replace("]", ")").replace(",", " ")
    forms = read(text, "<expect>")
    assert len(forms) == 1, f"one value expected, got {text!r}"
    return _form_value(forms[0])


def _form_value(f):
    from proto_ref.language.core import Symbol
    from proto_ref.language.reader import Atom

    if isinstance(f, Atom):
        if f.kind == "number":
            return float(f.value)
        if f.kind == "bool":
            return 1.0 if f.value else 0.0
        named = {"inf": math.inf, "-inf": -math.inf, "nan": math.nan,
                 "pi": math.pi, "e": math.e}
        if f.value in named:
            return named[f.value]
        raise AssertionError(f"not a literal: {f}")
    head = f.head_name()
    if head == "quote":
        return Symbol(f.items[1].value)
    if head in ("tup", "tuple"):
        return [_form_value(x) for x in f.items[1:]]
    if head in ("inf", "pi", "e") and len(f.items) == 1:
        return _form_value(f.items[0])
    if head == "-" and len(f.items) == 2:
        return -_form_value(f.items[1])
    raise AssertionError(f"not a literal: {f}")


def same(expected, actual) -> bool:
    """Equality of an expected and a computed value, 1e-9 on numbers."""
    from proto_ref.language.core import Symbol

    if isinstance(expected, Symbol):
        if isinstance(actual, str):
            return actual in (expected.name, f"'{expected.name}")
        if isinstance(actual, Symbol):
            return actual == expected
        from proto_ref.runtime import symbol_code
        return _num(actual) is not None and _num(actual) == symbol_code(expected.name)
    if isinstance(expected, list):
        if not isinstance(actual, (list, tuple)) or len(actual) != len(expected):
            return False
        return all(same(e, a) for e, a in zip(expected, actual))
    a = _num(actual)
    if a is None:
        return False
    e = float(expected)
    if math.isnan(e) or math.isnan(a):
        return math.isnan(e) and math.isnan(a)
    if math.isinf(e) or math.isinf(a):
        return e == a
    return abs(e - a) <= TOLERANCE * max(1.0, abs(e))


def _num(x):
    if isinstance(x, bool):
        return 1.0 if x else 0.0
    try:
        return float(x)
    except (TypeError, ValueError):
        return None


# ---------------------------------------------------------------------------
# Engines

def _api():
    try:
        return importlib.import_module("proto_ref.api")
    except ImportError:
        return None


def _engine_names():
    """Every engine the API registers, plus the two the project promises."""
    api = _api()
    names = list(DEFAULT_ENGINES)
    if api is not None:
        names += [n for n in getattr(api, "ENGINES", {}) if n not in names]
    return names


def _require_engine(engine: str):
    """Skip an engine that is not built yet; "reference" is never skipped."""
    api = _api()
    if api is None:
        pytest.skip("proto_ref.api is not importable yet")
    if engine == "reference":
        return
    available = getattr(api, "available_engines", None)
    names = available() if callable(available) else list(getattr(api, "ENGINES", {}))
    if engine not in names:
        pytest.skip(f"engine {engine!r} is not available")


def _run_kwargs(g: Golden, engine: str) -> dict:
    kw = {"engine": engine, "rounds": int(g.keys.get("rounds", "1")),
          "platform": g.keys.get("platform", DEFAULT_PLATFORM)}
    if "positions" in g.keys:
        kw["positions"] = json.loads(g.keys["positions"])
    n = g.keys.get("devices")
    kw["devices"] = int(n) if n is not None else len(kw.get("positions", [None]))
    if "positions" in kw:
        assert len(kw["positions"]) == kw["devices"], f"{g.path}: devices != positions"
    if "seed" in g.keys:
        kw["seed"] = int(g.keys["seed"])
    if "radius" in g.keys:
        kw["radius"] = float(g.keys["radius"])
    return kw


# ---------------------------------------------------------------------------
# The tests

GOLDENS = [read_header(p) for p in GOLDEN_FILES]
_RUN = [g for g in GOLDENS if g.kind in ("expect", "expect-each")]
_STATIC = [g for g in GOLDENS if g.kind in ("error", "expect-core")]


def _id(g: Golden) -> str:
    return str(g.path.relative_to(PROGRAMS))


def test_there_are_golden_programs():
    assert len(GOLDENS) >= 40


@pytest.mark.parametrize("g", GOLDENS, ids=_id)
def test_golden_states_an_expectation(g):
    assert g.kind != "none", (
        f"{g.path}: a golden program needs '; error:', '; expect-core:', "
        "'; expect:' or '; expect-each:' in its header")
    exclusive = [k for k in ("error", "expect-core", "expect", "expect-each") if k in g.keys]
    assert len(exclusive) == 1, f"{g.path}: one expectation per file, got {exclusive}"


def _loader():
    try:
        return importlib.import_module("proto_ref.language.loader")
    except ImportError:
        pytest.skip("the front end's loader is not importable yet")


def check_front_end(g: Golden) -> None:
    """An ``error`` or ``expect-core`` golden against the front end."""
    loader = _loader()
    from proto_ref.language.errors import ProtoError

    if g.kind == "error":
        m = re.match(r"(\d+):(\d+):\s*(.*)$", g.keys["error"])
        assert m, f"{g.path}: '; error: LINE:COL: text' expected"
        line, col, text = int(m.group(1)), int(m.group(2)), m.group(3)
        with pytest.raises(ProtoError) as info:
            loader.load(g.path)
        err = info.value
        assert (err.span.line, err.span.column) == (line, col), (
            f"{g.path}: error at {err.span.line}:{err.span.column}, expected "
            f"{line}:{col}: {err}")
        said = err.message + " " + (err.hint or "")
        assert text.lower() in said.lower(), f"{g.path}: {text!r} not in {said!r}"
        return
    program = loader.load(g.path)
    wanted = loader.parse(g.keys["expect-core"], filename=f"<expect-core {g.path.name}>",
                          path=(g.path.parent,))
    assert alpha_equal(program.main, wanted.main), (
        f"{g.path}:\n  got      {_core(program.main)}\n  expected {_core(wanted.main)}")


def alpha_equal(a, b, env: dict | None = None) -> bool:
    """Core trees equal up to a consistent renaming of bound variables.

    The expander's fresh names (``_c1``, ``_k2`` ...) are numbered per form,
    so an expected text that spells them need not number them alike.
    ``env`` maps a's bound names to b's (and is extended per binder).
    """
    from proto_ref.language import core as c

    env = env or {}
    if type(a) is not type(b):
        return False
    if isinstance(a, c.Var):
        return env.get(a.name, a.name) == b.name and (
            a.name in env or b.name not in env.values())
    if isinstance(a, c.Lit):
        return a == b
    if isinstance(a, c.Prim):
        return a.op == b.op and _all_alpha(a.args, b.args, env)
    if isinstance(a, c.Let):
        if len(a.bindings) != len(b.bindings):
            return False
        inner = dict(env)
        for (na, xa), (nb, xb) in zip(a.bindings, b.bindings):
            if not alpha_equal(xa, xb, inner):
                return False
            inner[na] = nb
        return alpha_equal(a.body, b.body, inner)
    if isinstance(a, c.Lambda):
        if len(a.params) != len(b.params):
            return False
        return alpha_equal(a.body, b.body, {**env, **dict(zip(a.params, b.params))})
    if isinstance(a, c.Call):
        return alpha_equal(a.fn, b.fn, env) and _all_alpha(a.args, b.args, env)
    if isinstance(a, c.Restrict):
        return alpha_equal(a.domain, b.domain, env) and alpha_equal(a.body, b.body, env)
    if isinstance(a, c.Rep):
        return (alpha_equal(a.init, b.init, env)
                and alpha_equal(a.evolve, b.evolve, {**env, a.var: b.var}))
    if isinstance(a, c.Nbr):
        return alpha_equal(a.body, b.body, env)
    return a == b


def _all_alpha(xs, ys, env) -> bool:
    return len(xs) == len(ys) and all(alpha_equal(x, y, env) for x, y in zip(xs, ys))


@pytest.mark.parametrize("g", _STATIC, ids=_id)
def test_golden_front_end(g):
    check_front_end(g)


def _core(e) -> str:
    from proto_ref.language.core import to_proto
    return to_proto(e)


@pytest.mark.parametrize("engine", _engine_names())
@pytest.mark.parametrize("g", _RUN, ids=_id)
def test_golden_value(g, engine):
    _require_engine(engine)
    import proto_ref

    kw = _run_kwargs(g, engine)
    source = g.path.read_text(encoding="utf-8")
    values = list(proto_ref.evaluate(source, **kw))
    assert len(values) == kw["devices"], f"{g.path}: {len(values)} values for {kw['devices']} devices"
    if g.kind == "expect":
        want = [parse_value(g.keys["expect"])] * kw["devices"]
    else:
        want = parse_value(g.keys["expect-each"])
        assert isinstance(want, list) and len(want) == kw["devices"], (
            f"{g.path}: expect-each needs one value per device")
    bad = [(i, w, v) for i, (w, v) in enumerate(zip(want, values)) if not same(w, v)]
    assert not bad, f"{g.path} [{engine}]: " + "; ".join(
        f"device {i}: expected {w}, got {v}" for i, w, v in bad)


# ---------------------------------------------------------------------------
# The runner's own helpers, checked on their own

@pytest.mark.parametrize("text, value", [
    ("3", 3.0), ("-2.5", -2.5), ("inf", math.inf), ("-inf", -math.inf),
    ("#t", 1.0), ("#f", 0.0), ("(tup 1 (tup 2 3))", [1.0, [2.0, 3.0]]),
    ("[2, 2]", [2, 2]), ("[inf, -inf, 1]", [math.inf, -math.inf, 1]),
    ("[[1, 0], [-1, 0]]", [[1, 0], [-1, 0]]),
])
def test_parse_value(text, value):
    assert same(value, parse_value(text)) and same(parse_value(text), value)


def test_parse_value_nan_and_symbol():
    from proto_ref.language.core import Symbol

    assert math.isnan(parse_value("nan"))
    assert parse_value("'stop") == Symbol("stop")


@pytest.mark.parametrize("expected, actual, ok", [
    (1.0, 1.0 + 1e-12, True), (1.0, 1.001, False), (math.inf, math.inf, True),
    (math.inf, 1e308, False), ([2, 2], [2.0, 2.0], True), ([2, 2], [2.0], False),
    ([2, 2], 2.0, False), (1.0, [1.0], False), (math.nan, math.nan, True),
    (0.0, math.nan, False),
])
def test_same(expected, actual, ok):
    assert same(expected, actual) is ok


def test_header_reader(tmp_path):
    p = tmp_path / "x.proto"
    p.write_text("; a description line\n; expect: [1, 2]\n; rounds: 3\n"
                 "(tup 1 2)\n; expect: 5\n", encoding="utf-8")
    g = read_header(p)
    assert g.kind == "expect" and g.keys == {"expect": "[1, 2]", "rounds": "3"}
    assert _run_kwargs(g, "reference") == {"engine": "reference", "rounds": 3, "devices": 1,
                                           "platform": "ideal"}


def _golden(tmp_path, text: str) -> Golden:
    p = tmp_path / "g.proto"
    p.write_text(text, encoding="utf-8")
    return read_header(p)


def test_runner_checks_error_goldens(tmp_path):
    check_front_end(_golden(tmp_path, "; error: 2:2: unknown\n(no-such-function 1)\n"))
    with pytest.raises(AssertionError):   # right error, wrong place
        check_front_end(_golden(tmp_path, "; error: 1:1: unknown\n(no-such-function 1)\n"))
    with pytest.raises(pytest.fail.Exception):   # no error at all
        check_front_end(_golden(tmp_path, "; error: 2:1: unknown\n(+ 1 2)\n"))


def test_runner_checks_core_goldens(tmp_path):
    check_front_end(_golden(tmp_path, "; expect-core: (let* ((a 1)) (+ a 2))\n"
                                      "(let ((a 1)) (+ a 2))\n"))
    with pytest.raises(AssertionError):
        check_front_end(_golden(tmp_path, "; expect-core: (+ 1 3)\n(+ 1 2)\n"))


def test_alpha_equal():
    from proto_ref.language.core import Lambda, Let, Lit, Prim, Rep, Var

    one = Lit(1.0)
    assert alpha_equal(Let((("_c1", one),), Var("_c1")), Let((("_c2", one),), Var("_c2")))
    assert not alpha_equal(Let((("a", one),), Var("a")), Let((("b", one),), Var("a")))
    assert not alpha_equal(Var("x"), Var("y"))            # free names must match
    assert alpha_equal(Rep("s", one, Prim("+", (Var("s"), one))),
                       Rep("t", one, Prim("+", (Var("t"), one))))
    assert not alpha_equal(Lambda(("x", "y"), Var("x")), Lambda(("x", "y"), Var("y")))
