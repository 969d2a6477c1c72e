"""Consistency of the one primitive table."""

import re

import pytest

from proto_ref.language import primitives as P

# Every primitive LANGUAGE.md lists that is a table entry (special forms
# are the expander's), as written there.
LANGUAGE_MD = """
+ - * / neg mod rem pow exp log log10 logn floor ceil round abs sqrt max min
denormalize denormalizeN
sin cos tan asin acos atan2 sinh cosh tanh asinh acosh atanh
= < > <= >= is-zero is-neg is-pos not xor rnd rndint
vdot vlen normalize polar-to-rect rect-to-polar rotate
tup tuple len elt 1st 2nd 3rd nul-tup slice fold map find position assoc
dt set-dt probe mux muxand muxor all null
nbr-range nbr-vec nbr-angle nbr-bearing nbr-lag is-self infinitesimal
min-hood max-hood any-hood all-hood int-hood
min-hood+ max-hood+ any-hood+ all-hood+ sum-hood fold-hood* fold-hood-plus*
mid coord area density hood-radius radio-range comm-range speed bearing sense
is-orange is-purple is-light button mov red green blue leds rgb flex clone die
radius wall-bump
""".split()

SPECIAL_FORMS = """def fun let let* letfed rep if where select case cond and or apply
defstruct quote once delay fold-time all-time any-time max-time min-time
int-time restrict nbr fold-hood fold-hood-plus id""".split()

# The + summaries leave out one point (measure zero): not flagged.
NOT_CONTINUOUS = {"sum-hood", "fold-hood*", "fold-hood-plus*", "rnd", "rndint", "mid"}


def test_every_language_md_primitive_is_in_the_table():
    missing = [n for n in LANGUAGE_MD if P.lookup(n) is None]
    assert missing == []


def test_special_forms_are_not_table_entries():
    assert [n for n in SPECIAL_FORMS if P.lookup(n) is not None] == []


def test_aliases_resolve_to_their_canonical_entry():
    for alias, canon in [("tuple", "tup"), ("nbr-bearing", "nbr-angle"),
                         ("radio-range", "hood-radius"), ("comm-range", "hood-radius")]:
        assert P.lookup(alias) is P.TABLE[canon]


def test_names_are_unique_across_entries():
    seen = [n for p in P.TABLE.values() for n in p.names]
    assert len(seen) == len(set(seen)) == len(P.all_names())


def test_register_refuses_a_duplicate_name():
    with pytest.raises(AssertionError):
        P.register(P.Primitive("sqrt", 1, 1, "scalar -> scalar", "pointwise",
                               "pointwise", "dup"))


@pytest.mark.parametrize("p", list(P.TABLE.values()), ids=lambda p: p.name)
def test_entry_is_well_formed(p):
    assert p.family in P.FAMILIES and p.kind in P.KINDS
    assert p.doc.endswith(".") and len(p.doc) < 120
    assert "\n" not in p.doc
    sig = P.parse_signature(p.signature)
    if not sig.variadic:
        assert p.max_args == len(sig.params), "fixed signature, fixed arity"
    else:
        assert p.max_args is None and p.min_args >= len(sig.params) - 1
    computes = p.kind in ("pointwise", "summary", "higher", "measure", "random")
    assert (p.impl is not None) == computes
    assert (p.null is not None) == (p.kind == "actuator")
    if p.kind == "measure":
        assert p.min_args == p.max_args == 0 and sig.result.startswith("field[")
    if p.kind == "summary":
        assert sig.params[0].startswith("field[") and p.family == "neighbourhood"


def test_continuity_flags_are_exactly_the_listed_ones():
    flagged = {p.name for p in P.TABLE.values() if not p.continuous}
    assert flagged == NOT_CONTINUOUS


def test_arity_checks():
    assert P.lookup("+").accepts(5) and not P.lookup("+").accepts(0)
    assert P.lookup("mux").accepts(3) and not P.lookup("mux").accepts(2)
    assert P.lookup("nul-tup").arity_text() == "0"
    assert P.lookup("tup").arity_text() == "at least 0"


def test_parse_signature():
    s = P.parse_signature("number, scalar... -> number")
    assert s.params == ("number", "scalar") and s.variadic and s.result == "number"
    assert s.param(0) == "number" and s.param(7) == "scalar"
    assert P.parse_signature("-> field[vector]").params == ()
    assert P.parse_signature("fn, T, field[U] -> T").params == ("fn", "T", "field[U]")
    for bad in ("scalar", "scalar -> float", "... -> scalar", "field[nope] -> T"):
        with pytest.raises(ValueError):
            P.parse_signature(bad)


def test_shape_error_is_not_a_proto_error():
    from proto_ref.language.errors import ProtoError
    assert not issubclass(P.PrimitiveShapeError, ProtoError)


def test_docs_language_md_is_up_to_date():
    from proto_ref.language import docgen
    text = docgen.DOC_PATH.read_text(encoding="utf-8")
    assert text == docgen.render(), \
        "docs/language.md is stale: run python -m proto_ref.language.docgen"
    for p in P.TABLE.values():
        assert re.search(re.escape(f"`{p.name}`"), text)
