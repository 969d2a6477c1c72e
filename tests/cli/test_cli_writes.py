"""The CLI's writes (issue 16): checked before the run, atomic, 73/74 with
the path and the reason, never a traceback."""

import errno
import os
import stat

import pytest

from proto_ref.cli import main


@pytest.fixture
def prog(tmp_path):
    p = tmp_path / "p.proto"
    p.write_text("(+ (sense 1) 1)\n")
    return p


def _no_run(monkeypatch):
    import proto_ref.compare as C
    from proto_ref.compare import runner

    def boom(*a, **k):
        raise AssertionError("the run started before the outputs were checked")

    monkeypatch.setattr(C, "compare", boom)
    monkeypatch.setattr(runner, "swarm_only", boom)


def test_compare_json_onto_a_directory_exits_73_before_the_run(tmp_path, prog, capsys,
                                                               monkeypatch):
    _no_run(monkeypatch)
    code = main(["compare", str(prog), "--json", str(tmp_path), "-o", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 73 and str(tmp_path) in err and "directory" in err
    assert "Traceback" not in err


def test_compare_and_run_out_under_a_file_exit_73_before_the_run(tmp_path, prog, capsys,
                                                                 monkeypatch):
    _no_run(monkeypatch)
    (tmp_path / "f").write_text("")
    for verb in ("compare", "run"):
        assert main([verb, str(prog), "-o", str(tmp_path / "f" / "out")]) == 73
        assert "not a directory" in capsys.readouterr().err


def test_compile_o_dev_null_keeps_the_device(prog, capsys):
    assert main(["compile", str(prog), "-o", "/dev/null"]) == 0
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_compile_o_full_disk_keeps_the_old_script_and_exits_74(tmp_path, prog, capsys,
                                                               monkeypatch):
    out = tmp_path / "p.script"
    assert main(["compile", str(prog), "-o", str(out)]) == 0
    good = out.read_bytes()
    real = os.write

    def full(fd, data):
        if fd > 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd, data)

    monkeypatch.setattr(os, "write", full)
    code = main(["compile", str(prog), "-o", str(out)])
    monkeypatch.setattr(os, "write", real)
    err = capsys.readouterr().err
    assert code == 74 and "no space left" in err and str(out) in err
    assert out.read_bytes() == good
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.proto", "p.script"]


def test_compile_o_a_directory_exits_73_and_names_it(tmp_path, prog, capsys):
    assert main(["compile", str(prog), "-o", str(tmp_path)]) == 73
    err = capsys.readouterr().err
    assert f"cannot write '{tmp_path}'" in err and "a directory" in err
