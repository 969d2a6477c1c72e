"""Runner for the front-end golden programs (tests/programs/core, errors).

Same header format as tests/test_golden.py (``; expect-core: TEXT`` or
``; error: LINE:COL: substring``); in addition every error program is fed
to ``proto-ref check`` and must exit 65 with a located diagnostic and no
traceback.
"""

import re
from pathlib import Path

import pytest

from proto_ref.cli import main as cli_main
from proto_ref.language.core import to_proto
from proto_ref.language.errors import ProtoError
from proto_ref.language.loader import load, parse

PROGRAMS = Path(__file__).resolve().parents[1] / "programs"
FILES = sorted([*PROGRAMS.glob("core/*.proto"), *PROGRAMS.glob("errors/*.proto")])
_HEADER = re.compile(r"^;+\s*(expect-core|error)\s*:\s*(.*?)\s*$")


def header(path: Path) -> tuple:
    for line in path.read_text(encoding="utf-8").splitlines():
        m = _HEADER.match(line.strip())
        if m:
            return m.group(1), m.group(2)
        if line.strip() and not line.strip().startswith(";"):
            break
    raise AssertionError(f"{path}: no '; expect-core:' or '; error:' header")


def _id(p: Path) -> str:
    return f"{p.parent.name}/{p.name}"


def test_both_folders_have_programs():
    assert any(p.parent.name == "core" for p in FILES)
    assert any(p.parent.name == "errors" for p in FILES)


@pytest.mark.parametrize("path", FILES, ids=_id)
def test_golden_program(path, capsys):
    kind, text = header(path)
    if kind == "expect-core":
        got = load(path).main
        want = parse(text, filename="<expect-core>", path=(path.parent,)).main
        assert got == want, f"\n  got      {to_proto(got)}\n  expected {to_proto(want)}"
        return
    m = re.match(r"(\d+):(\d+):\s*(.*)$", text)
    assert m, f"{path}: '; error: LINE:COL: text' expected"
    line, col, words = int(m.group(1)), int(m.group(2)), m.group(3)
    with pytest.raises(ProtoError) as info:
        load(path)
    err = info.value
    assert (err.span.line, err.span.column) == (line, col), str(err)
    assert words.lower() in (err.message + " " + (err.hint or "")).lower(), str(err)
    code = cli_main(["check", str(path)])
    out = capsys.readouterr()
    assert "Traceback" not in out.err + out.out
    if "only defines functions" in err.message:
        # a file of definitions (a library file) is fine for check, not for load
        assert code == 0 and "no main expression" in out.out
        return
    assert code == 65
    assert out.err.startswith(f"{path}:{line}:{col}: error: ")
