"""Values that used to give tracebacks (issue 16): located errors, the same
on both engines, exit 65 (or 64 for a bad flag), never a traceback."""

import pytest

from proto_ref.cli import main


def _run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    assert "Traceback" not in out.err
    return code, out.out, out.err


@pytest.mark.parametrize("expr,says", [
    ("(sense (/ 0 0))", "sense reads user sensor 1, 2 or 3, not nan"),
    ("(sense (/ 1 0))", "not inf"),
    ("(sense 7)", "not 7"),
    ("(sense 1.5)", "not 1.5"),
    ("(probe 1 (/ -1 0))", "probe channel must be a whole number, not -inf"),
    ("(probe 1 0.5)", "not 0.5"),
])
def test_bad_channels_are_the_same_located_error_on_both_engines(capsys, expr, says):
    errs = []
    for engine in ("reference", "vm"):
        code, _, err = _run(capsys, "eval", expr, "--engine", engine)
        assert code == 65 and says in err and err.startswith("<expr>:1:")
        errs.append(err.splitlines()[0].split(": error: ")[1])
    assert errs[0] == errs[1]


def test_good_channels_still_work(capsys):
    assert _run(capsys, "eval", "(+ (sense 2) (probe 3 4))", "--engine", "vm")[1] == "3\n"


@pytest.mark.parametrize("argv,says", [
    (["--radius", "1e308", "--engine", "vm"], "radius must be a finite number"),
    (["--radius", "nan"], "radius must be a finite number"),
    (["--rounds", "9000000000000000000"], "over the limit"),
    (["-n", "100000000000"], "over the limit"),
])
def test_eval_arguments_out_of_range_are_errors(capsys, argv, says):
    code, _, err = _run(capsys, "eval", "(+ 1 2)", *argv)
    assert code == 65 and says in err


@pytest.mark.parametrize("argv,says", [
    (["--seed", "-1"], "argument --seed: expected 0 to 18446744073709551615, got -1"),
    (["--seed", str(2 ** 64)], "argument --seed: expected 0 to"),
    (["--rounds", "-3"], "argument --rounds: expected at least 1, got -3"),
    (["-n", "0"], "argument -n/--devices: expected at least 1, got 0"),
])
def test_eval_flags_out_of_range_are_usage_errors(capsys, argv, says):
    with pytest.raises(SystemExit) as e:
        main(["eval", "(+ 1 2)", *argv])
    assert e.value.code == 64 and says in capsys.readouterr().err


def test_eval_missing_path_entry_is_an_error(capsys, tmp_path):
    code, _, err = _run(capsys, "eval", "(+ 1 2)", "--path", str(tmp_path / "nope"))
    assert code == 65 and "does not exist" in err


@pytest.mark.parametrize("flag", ["--fps", "--snapshots"])
def test_run_frame_counts_are_usage_errors(capsys, tmp_path, flag):
    prog = tmp_path / "p.proto"
    prog.write_text("(sense 1)\n")
    with pytest.raises(SystemExit) as e:
        main(["run", str(prog), flag, "-1" if flag == "--snapshots" else "0"])
    assert e.value.code == 64


def test_disasm_of_a_device_or_a_huge_file_is_refused_at_once(capsys, tmp_path, monkeypatch):
    code, _, err = _run(capsys, "disasm", "/dev/zero")
    assert code == 65 and "character device" in err
    big = tmp_path / "big.script"
    big.write_bytes(b"\0" * 2000)
    monkeypatch.setenv("PROTO_REF_MAX_SCRIPT_BYTES", "1000")
    code, _, err = _run(capsys, "disasm", str(big))
    assert code == 65 and "larger than 1000 bytes" in err and "PROTO_REF_MAX_SCRIPT_BYTES" in err


def test_diagnostics_show_terminal_and_bidi_controls_as_escapes(capsys, tmp_path):
    f = tmp_path / "evil.proto"
    f.write_text("(+ 1 \x1b[2Jred\u202e)\n", encoding="utf-8")
    code, _, err = _run(capsys, "check", str(f))
    assert code == 65 and "\x1b" not in err and "\u202e" not in err
    assert "\\x1b[2Jred\\u202e" in err
    line, caret = err.splitlines()[1:3]
    assert caret.index("^") == line.index("\\x1b") and caret.count("^") == len("\\x1b[2Jred\\u202e")


def test_check_warns_of_channel_faults_its_constants_make_certain(capsys, tmp_path):
    prog = tmp_path / "p.proto"
    prog.write_text("(def f (x) (sense x))\n(+ (f 7) (probe 1 (/ 1 2)) (sense 2))\n")
    code, out, _ = _run(capsys, "check", str(prog))
    assert code == 0
    assert f"warning: {prog}:1:12: sense reads user sensor 1, 2 or 3, not 7" in out
    assert f"warning: {prog}:2:10: probe channel must be a whole number, not 0.5" in out
    # the place is where either engine raises it at run time
    code, _, err = _run(capsys, "eval", str(prog), "--engine", "vm")
    assert code == 65 and err.startswith(f"{prog}:1:12: error: sense reads")
    prog.write_text("(+ (sense 3) (probe 1 2))\n")
    assert "warning" not in _run(capsys, "check", str(prog))[1]
