"""``proto-ref parse`` and ``proto-ref check``: output, JSON, exit codes."""

import json
import subprocess
import sys

import pytest

from proto_ref.cli import main
from proto_ref.cli.check import ABSTRACTION_NOTE, non_continuous
from proto_ref.language.loader import source_unit


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_parse_prints_the_core_program(capsys):
    code, out, _ = run(capsys, "parse", "-e", "(if (> (sense 1) 0) 1 2)")
    assert code == 0
    assert out.split() == ("(let* ((_c1 (> (sense 1) 0))) "
                           "(mux _c1 (restrict _c1 1) (restrict (not _c1) 2)))").split()


def test_parse_json_lists_defs_and_main(capsys, tmp_path):
    f = tmp_path / "p.proto"
    f.write_text("(def inc (x) (+ x 1))\n(inc 2)\n")
    code, out, _ = run(capsys, "parse", "--json", str(f))
    assert code == 0
    data = json.loads(out)
    assert data["ok"] and data["main"] == "(inc 2)"
    assert data["defs"] == [{"name": "inc", "params": ["x"], "core": "(+ x 1)"}]


def test_parse_with_path_entries(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "triple.proto").write_text("(def triple (x) (* 3 x))")
    code, out, _ = run(capsys, "parse", "--path", str(lib), "-e", "(triple 1)")
    assert code == 0 and "(def triple (x) (* 3 x))" in out


def test_check_ok_and_lists_non_continuous_primitives(capsys):
    code, out, _ = run(capsys, "check", "-e", "(+ (mid) (min-hood+ (nbr 1)))")
    assert code == 0
    assert "<expr>: ok" in out
    assert "non-continuous primitives reaching the output: mid (<expr>:1:4)" in out
    assert ABSTRACTION_NOTE in out
    # min-hood+ leaves out one point, a set of measure zero: not flagged
    assert "min-hood+" not in out.split("non-continuous primitives")[1].splitlines()[0]


def test_check_json(capsys):
    code, out, _ = run(capsys, "check", "--json", "-e", "(mid)")
    data = json.loads(out)
    assert code == 0 and data["ok"]
    assert data["non_continuous"] == [{"name": "mid", "file": "<expr>", "line": 1, "column": 1}]


def test_non_continuous_follows_reachable_defs():
    unit, _ = source_unit("(def f () (mid)) (def g () (rnd 0 1)) (f)")
    assert [n for n, _ in non_continuous(unit)] == ["mid"]


def test_check_a_defs_only_library_file(capsys, tmp_path):
    f = tmp_path / "lib.proto"
    f.write_text("(def f (x) (+ x 1))")
    code, out, _ = run(capsys, "check", str(f))
    assert code == 0 and "no main expression" in out


@pytest.mark.parametrize("expr,where", [
    ("(+ 1 2", "<expr>:1:7: error: missing ) to close ( opened at 1:1"),
    ("(mni-hood 1)", "<expr>:1:2: error: unknown name 'mni-hood'"),
    ("(not 1 2)", "<expr>:1:1: error: not expects 1 argument, got 2"),
    ("(let (x 1) x)", "<expr>:1:7: error: let expects ((name value) ...) then a body"),
])
def test_program_errors_exit_65_with_a_located_message(capsys, expr, where):
    code, out, err = run(capsys, "check", "-e", expr)
    assert code == 65
    assert err.startswith(where) and "Traceback" not in err
    assert "^" in err


def test_program_errors_as_json(capsys):
    code, out, _ = run(capsys, "check", "--json", "-e", "(nbr (nbr 1))")
    data = json.loads(out)
    assert code == 65 and not data["ok"]
    (d,) = data["diagnostics"]
    assert d["kind"] == "ProtoTypeError" and (d["line"], d["column"]) == (1, 6)


def test_usage_errors_exit_64(capsys, tmp_path):
    assert run(capsys, "check")[0] == 64
    assert run(capsys, "parse", "-e", "1", str(tmp_path / "x.proto"))[0] == 64


def test_missing_and_non_utf8_files_exit_65(capsys, tmp_path):
    code, _, err = run(capsys, "check", str(tmp_path / "nope.proto"))
    assert code == 65 and "no such file" in err
    bad = tmp_path / "bad.proto"
    bad.write_bytes(b"(+ 1 \xff)")
    code, _, err = run(capsys, "parse", str(bad))
    assert code == 65 and f"{bad}:1:6: error: file is not UTF-8" in err


def test_console_script_runs_without_traceback(tmp_path):
    deep = tmp_path / "deep.proto"
    deep.write_text("(" * 10000 + ")" * 10000)
    r = subprocess.run([sys.executable, "-m", "proto_ref", "check", str(deep)],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 65
    assert "nesting deeper than" in r.stderr and "Traceback" not in r.stderr
