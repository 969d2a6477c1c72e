"""Never crash: on arbitrary input the front end and CLI fail only politely."""

import contextlib
import io

import pytest
from hypothesis import given, strategies as st

from proto_ref.cli import main
from proto_ref.language.errors import ProtoError

from .strategies import budget, Flags, programs

proto = pytest.importorskip("proto_ref.language.loader")

_ALPHABET = st.sampled_from(list("()()' ;#\n\t-+.e0123456789abcdfhimnoprstuvx") +
                            ["nbr", "rep", "if", "let", "def", "fun", "tup", "min-hood", "inf"])
sexp_like = st.lists(_ALPHABET, max_size=60).map("".join)


@given(st.one_of(st.text(max_size=80), sexp_like))
def test_reader_raises_only_proto_errors(text):
    """Claim: reading arbitrary text either yields a Program or raises a ProtoError."""
    try:
        proto.parse(text)
    except ProtoError:
        pass


@budget(100)
@given(text=sexp_like)
def test_check_exits_0_or_65(text):
    """Claim: `proto-ref check -e TEXT` exits 0 or 65 and never prints a traceback."""
    err, out = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = main(["check", f"--expr={text}"])
    assert code in (0, 65)
    assert "Traceback" not in err.getvalue() + out.getvalue()


@budget(60)
@given(programs(Flags(max_depth=3)))
def test_generated_programs_check_clean(prog):
    """Claim: every generated well-typed program passes `proto-ref check`."""
    text, _ = prog
    assert main(["check", "-e", text]) == 0, text
