"""Text → syntax tree: ``Atom`` and ``ListForm`` nodes, each with a ``Span``.

The reader works in two steps so that no step can recurse on deep input:

1. an iterative scan of the token stream checks parentheses, quotes, atoms
   and the nesting depth, and reports the frequent mistakes with friendly
   labels ("missing ) to close ( opened at 3:5", "stray )", "bad number");
2. lark's LALR parser (iterative) builds the tree through an inline
   transformer, so no recursive tree walk happens here either.

Nesting is bounded by ``MAX_DEPTH`` so the recursive passes after the reader
(expansion, interpretation, printing) stay far from Python's recursion
limit. Every lark error is translated into ``ProtoSyntaxError`` here, at the
boundary; callers never see a lark exception.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache

from lark import Lark, Token, Transformer
from lark.exceptions import LarkError, UnexpectedCharacters, UnexpectedInput

from .errors import ProtoSyntaxError, Span, remember_source

# Deep enough for any hand-written program (the paper's deepest is ~15),
# shallow enough that expansion (a few frames per level, more for `if`) and
# the evaluators' recursion stay well inside Python's default limit.
MAX_DEPTH = 200

_NUMBER = re.compile(r"[+-]?(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?\Z")
_LOOKS_NUMERIC = re.compile(r"[+-]?\.?\d")
# `1st`, `2nd`, `3rd` are primitive names, not malformed numbers.
_ORDINAL = re.compile(r"\d+(st|nd|rd|th)\Z")
_BOOLEANS = {"#t": True, "#true": True, "#f": False, "#false": False}


@dataclass(frozen=True)
class Atom:
    """A number, a boolean or a name. ``kind`` is "number", "bool" or "name"."""

    kind: str
    value: object  # float for numbers, bool for booleans, str for names
    span: Span

    @property
    def is_name(self) -> bool:
        return self.kind == "name"

    def __str__(self) -> str:
        if self.kind == "bool":
            return "#t" if self.value else "#f"
        if self.kind == "number":
            return _number_text(self.value)
        return str(self.value)


@dataclass(frozen=True)
class ListForm:
    """A parenthesised form; ``'x`` reads as ``(quote x)``."""

    items: tuple
    span: Span

    @property
    def head(self):
        return self.items[0] if self.items else None

    def head_name(self) -> str | None:
        h = self.head
        return h.value if isinstance(h, Atom) and h.is_name else None

    def __str__(self) -> str:
        return "(" + " ".join(str(i) for i in self.items) + ")"


Form = Atom | ListForm


def _number_text(v: float) -> str:
    return str(int(v)) if float(v).is_integer() and abs(v) < 1e15 else repr(float(v))


def classify(text: str) -> tuple[str, object] | None:
    """(kind, value) of an atom's text, or None if it is a malformed number."""
    if text in _BOOLEANS:
        return "bool", _BOOLEANS[text]
    if text.startswith("#"):
        return None
    if _NUMBER.match(text):
        return "number", float(text)
    if _LOOKS_NUMERIC.match(text) and not _ORDINAL.match(text):
        return None
    return "name", text


# ---------------------------------------------------------------------------

@lru_cache(maxsize=1)
def _parser() -> Lark:
    return Lark.open("grammar.lark", rel_to=__file__, parser="lalr", lexer="basic",
                     propagate_positions=True, maybe_placeholders=False,
                     transformer=_Build())


def grammar() -> Lark:
    """A lark parser for the grammar without the tree builder (for tools
    such as ``hypothesis.extra.lark.from_lark``)."""
    return Lark.open("grammar.lark", rel_to=__file__, parser="lalr", lexer="basic",
                     propagate_positions=True)


class _Build(Transformer):
    """Inline LALR callbacks: each runs once per reduction, never recursively."""

    def __init__(self):
        super().__init__()
        self.filename = "<expr>"

    def _span(self, first: Token, last: Token) -> Span:
        return Span(self.filename, first.line, first.column, last.end_line, last.end_column)

    def start(self, items):
        return list(items)

    def atom(self, children):
        tok = children[0]
        kind, value = classify(str(tok))
        return Atom(kind, value, self._span(tok, tok))

    def list(self, children):
        lpar, *items, rpar = children
        return ListForm(tuple(items), self._span(lpar, rpar))

    def quoted(self, children):
        q, item = children
        s = item.span
        span = Span(self.filename, q.line, q.column, s.end_line, s.end_column)
        head = Atom("name", "quote", self._span(q, q))
        return ListForm((head, item), span)


def _tok_span(filename: str, tok: Token) -> Span:
    return Span(filename, tok.line, tok.column, tok.end_line, tok.end_column)


def _scan(text: str, filename: str) -> None:
    """Check parentheses, quotes, atoms and depth iteratively, before parsing.

    The stack holds the open ``(`` tokens and the pending ``'`` tokens (a
    quote is open until the next complete item), so its height is the
    nesting depth the parser and later passes will see.
    """
    stack: list[Token] = []
    last = None

    def item_done():
        while stack and stack[-1].type == "QUOTE":
            stack.pop()

    try:
        for tok in _parser().lex(text):
            last = tok
            if tok.type in ("LPAR", "QUOTE"):
                stack.append(tok)
                if len(stack) > MAX_DEPTH:
                    raise ProtoSyntaxError(
                        f"nesting deeper than {MAX_DEPTH} levels",
                        _tok_span(filename, tok),
                        hint="split the expression with let or def")
            elif tok.type == "RPAR":
                if stack and stack[-1].type == "QUOTE":
                    raise ProtoSyntaxError("' must be followed by an expression",
                                           _tok_span(filename, stack[-1]))
                if not stack:
                    raise ProtoSyntaxError("stray ) with no ( to close",
                                           _tok_span(filename, tok),
                                           hint="delete it, or add the missing ( before it")
                stack.pop()
                item_done()
            else:
                if classify(str(tok)) is None:
                    raise ProtoSyntaxError(f"bad number '{tok}'", _tok_span(filename, tok),
                                           hint=_bad_atom_hint(str(tok)))
                item_done()
    except UnexpectedCharacters as e:
        raise _unexpected_char(e, text, filename) from None
    if stack:
        top = stack[-1]
        if top.type == "QUOTE":
            raise ProtoSyntaxError("' must be followed by an expression",
                                   _tok_span(filename, top))
        end = _end_span(text, filename, last)
        raise ProtoSyntaxError(
            f"missing ) to close ( opened at {top.line}:{top.column}", end,
            hint=f"the ( at {top.line}:{top.column} is never closed")


def _bad_atom_hint(text: str) -> str:
    if text.startswith("#"):
        return "booleans are written #t and #f"
    return "a number looks like 3, -2.5 or 1e-3; a name cannot start with a digit"


def _end_span(text: str, filename: str, last: Token | None) -> Span:
    if last is None:
        return Span(filename, 1, 1, 1, 1)
    return Span(filename, last.end_line, last.end_column, last.end_line, last.end_column + 1)


def _unexpected_char(e: UnexpectedCharacters, text: str, filename: str) -> ProtoSyntaxError:
    ch = text[e.pos_in_stream] if 0 <= e.pos_in_stream < len(text) else "?"
    span = Span(filename, e.line, e.column, e.line, e.column + 1)
    if ch == '"':
        return ProtoSyntaxError('unexpected character \'"\': Proto has no strings', span,
                                hint="use a quoted symbol such as 'stop")
    return ProtoSyntaxError(f"unexpected character {ch!r}", span)


def read(text: str, filename: str = "<expr>") -> list:
    """Read every top-level form of ``text``.

    Raises:
        ProtoSyntaxError: for any text that is not a well-formed program.
    """
    remember_source(filename, text)
    _scan(text, filename)
    parser = _parser()
    builder = parser.options.transformer
    builder.filename = filename
    try:
        return parser.parse(text)
    except UnexpectedInput as e:  # the scan should have caught it; stay located
        line, col = getattr(e, "line", 0) or 0, getattr(e, "column", 0) or 0
        raise ProtoSyntaxError("malformed expression", Span(filename, line, col)) from None
    except LarkError as e:
        raise ProtoSyntaxError(f"malformed program: {e}", Span(filename)) from None
