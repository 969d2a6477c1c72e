"""The reader: positions, atoms, and located syntax errors."""

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.lark import from_lark

from proto_ref.language.errors import ProtoError, ProtoSyntaxError, Span
from proto_ref.language.reader import MAX_DEPTH, Atom, ListForm, grammar, read


def test_spans_of_atoms_and_lists_include_their_end():
    (form,) = read("(+ 1\n   min-hood+)", "f.proto")
    assert isinstance(form, ListForm)
    assert form.span == Span("f.proto", 1, 1, 2, 14)
    plus, one, mh = form.items
    assert plus.span == Span("f.proto", 1, 2, 1, 3)
    assert one.span == Span("f.proto", 1, 4, 1, 5)
    assert mh == Atom("name", "min-hood+", Span("f.proto", 2, 4, 2, 13))


@pytest.mark.parametrize("text,kind,value", [
    ("3", "number", 3.0), ("-2.5", "number", -2.5), ("1e-3", "number", 0.001),
    ("+4", "number", 4.0), (".5", "number", 0.5), ("7.", "number", 7.0),
    ("#t", "bool", True), ("#f", "bool", False),
    ("min-hood+", "name", "min-hood+"), ("1st", "name", "1st"), ("2nd", "name", "2nd"),
    ("nbr-range", "name", "nbr-range"), ("<=", "name", "<="), ("-", "name", "-"),
    ("is-zero?", "name", "is-zero?"), ("a.b_c:d!", "name", "a.b_c:d!"),
    ("-inf", "name", "-inf"), ("dir/name", "name", "dir/name"), ("...", "name", "..."),
])
def test_atoms_are_classified(text, kind, value):
    (a,) = read(text)
    assert (a.kind, a.value) == (kind, value)


def test_quote_reads_as_quote_form_and_comments_are_skipped():
    forms = read("; a comment\n'stop ; trailing\n(quote go)")
    assert [str(f) for f in forms] == ["(quote stop)", "(quote go)"]
    assert forms[0].span == Span("<expr>", 2, 1, 2, 6)
    assert forms[0].items[0].value == "quote"


def test_nested_lists_and_several_top_level_forms():
    forms = read("(def f (x) (+ x 1)) (f 2)")
    assert len(forms) == 2
    assert str(forms[0]) == "(def f (x) (+ x 1))"
    assert forms[1].head_name() == "f"


def _syntax_error(text):
    with pytest.raises(ProtoSyntaxError) as info:
        read(text, "bad.proto")
    return info.value


def test_missing_close_paren_names_the_open_paren():
    e = _syntax_error("(def f (x)\n  (+ x 1)\n")
    assert "missing ) to close ( opened at 1:1" in e.message
    assert e.span.file == "bad.proto" and e.span.line == 2


def test_missing_close_paren_reports_the_innermost_unclosed():
    e = _syntax_error("(a (b (c)")
    assert "opened at 1:4" in e.message


def test_stray_close_paren_is_located():
    e = _syntax_error("(+ 1 2))")
    assert "stray )" in e.message
    assert (e.span.line, e.span.column) == (1, 8)


@pytest.mark.parametrize("text,col", [("1.2.3", 1), ("(+ 3x 1)", 4), ("(f 1..2)", 4),
                                      ("#q", 1), ("-1-", 1)])
def test_bad_numbers_are_located(text, col):
    e = _syntax_error(text)
    assert "bad number" in e.message
    assert e.span.column == col


def test_strings_are_not_proto():
    e = _syntax_error('(f "x")')
    assert "no strings" in e.message and e.span.column == 4


def test_dangling_quote():
    assert "' must be followed" in _syntax_error("(f ')").message
    assert "' must be followed" in _syntax_error("'").message


@pytest.mark.parametrize("text", ["(" * 10000 + ")" * 10000, "(" * 10000, "'" * 10000 + "x",
                                  "(f " * 10000 + ")" * 10000],
                         ids=["balanced", "unclosed", "quotes", "calls"])
def test_ten_thousand_levels_give_a_clear_error_not_recursion(text):
    e = _syntax_error(text)
    assert f"nesting deeper than {MAX_DEPTH} levels" in e.message
    assert e.span.line == 1


def test_nesting_at_the_bound_is_read():
    text = "(tup " * MAX_DEPTH + "1" + ")" * MAX_DEPTH
    (form,) = read(text)
    depth = 0
    while isinstance(form, ListForm):
        form, depth = form.items[1], depth + 1
    assert depth == MAX_DEPTH


def test_error_format_shows_line_and_caret():
    e = _syntax_error("(+ 1\n   3x)")
    text = e.format()
    assert text.startswith("bad.proto:2:4: error: bad number '3x'")
    assert "   3x)" in text and "^^" in text


@settings(max_examples=200)
@given(st.text(alphabet=st.characters(codec="utf-8"), max_size=60))
def test_reader_raises_only_proto_errors_on_arbitrary_text(text):
    try:
        read(text)
    except ProtoError:
        pass


@settings(max_examples=200)
@given(st.text(alphabet="()'; \n#.-+e1x", max_size=40))
def test_reader_raises_only_proto_errors_on_paren_soup(text):
    try:
        read(text)
    except ProtoError:
        pass


@settings(max_examples=100)
@given(from_lark(grammar()))
def test_grammar_generated_text_reads_or_fails_cleanly(text):
    try:
        forms = read(text)
    except ProtoSyntaxError as e:  # e.g. generated atoms that are bad numbers
        assert e.span.line >= 1
    else:
        assert all(isinstance(f, (Atom, ListForm)) for f in forms)
