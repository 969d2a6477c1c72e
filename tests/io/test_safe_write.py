"""Safe writes (issue 16): no destroyed devices or links, atomic files and
sets, pre-flight checks, stale temporaries removed, exit 73/74."""

import errno
import os
import signal
import stat
import subprocess
import sys
import textwrap
import threading
import time

import pytest

from proto_ref import io as sio
from proto_ref.io import ProtoOutputError, write_file, write_set


def _tmp_left(d):
    return [p.name for p in d.iterdir() if p.name.startswith(".") and ".tmp" in p.name]


def test_a_character_device_is_written_into_not_replaced():
    write_file("/dev/null", "{}\n")
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


def test_a_fifo_is_written_into_and_stays_a_fifo(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []

    def reader():
        with open(fifo, "rb") as f:
            got.append(f.read())

    t = threading.Thread(target=reader)
    t.start()
    for _ in range(100):            # the reader must be there before the write
        time.sleep(0.01)
        try:
            write_file(fifo, "hello")
            break
        except ProtoOutputError as e:
            assert "no reader" in e.reason
    t.join(5)
    assert got == [b"hello"] and stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_a_fifo_without_reader_is_refused_not_a_hang(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(ProtoOutputError) as e:
        write_file(fifo, "x")
    assert e.value.exit_code == 73 and "no reader" in e.value.message
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_a_symlink_is_followed_and_stays_a_link(tmp_path):
    target = tmp_path / "real.json"
    target.write_text("old")
    link = tmp_path / "link.json"
    link.symlink_to(target)
    write_file(link, "new")
    assert link.is_symlink() and target.read_text() == "new"
    dangling = tmp_path / "dangling.json"
    dangling.symlink_to(tmp_path / "made.json")
    write_file(dangling, "x")
    assert dangling.is_symlink() and (tmp_path / "made.json").read_text() == "x"


def test_a_symlink_loop_and_a_directory_are_refused(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.symlink_to(b)
    b.symlink_to(a)
    with pytest.raises(ProtoOutputError) as e:
        write_file(a, "x")
    assert e.value.exit_code == 73 and "loop" in e.value.reason
    with pytest.raises(ProtoOutputError) as e:
        write_file(tmp_path, "x")
    assert "a directory" in e.value.reason and tmp_path.is_dir()


def test_full_disk_keeps_the_old_file_and_exits_74(tmp_path, monkeypatch):
    f = tmp_path / "r.json"
    f.write_text("old")
    real = os.write

    def full(fd, data):
        if fd > 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd, data)

    monkeypatch.setattr(os, "write", full)
    with pytest.raises(ProtoOutputError) as e:
        write_file(f, "new")
    monkeypatch.setattr(os, "write", real)
    assert e.value.exit_code == 74 and "no space" in e.value.reason.lower()
    assert str(f) in e.value.message
    assert f.read_text() == "old" and _tmp_left(tmp_path) == []


def test_mode_of_a_replaced_file_is_kept(tmp_path):
    f = tmp_path / "s.script"
    f.write_text("old")
    f.chmod(0o640)
    write_file(f, "new")
    assert stat.S_IMODE(f.stat().st_mode) == 0o640


def test_preflight_refuses_a_folder_under_a_file(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(ProtoOutputError) as e:
        sio.preflight(dirs=[tmp_path / "file" / "out"])
    assert e.value.exit_code == 73
    with pytest.raises(ProtoOutputError):
        sio.preflight(files=[tmp_path / "file" / "x.json"])
    with pytest.raises(ProtoOutputError):
        sio.preflight(files=[tmp_path])                 # a directory where a file goes
    sio.preflight(files=[tmp_path / "new" / "deep" / "x.json"], dirs=[tmp_path / "o"])
    assert not (tmp_path / "new").exists()              # a check creates nothing


def test_preflight_reports_a_read_only_place(tmp_path, monkeypatch):
    real = os.open

    def ro(path, flags, *a, **k):
        if flags & os.O_CREAT:
            raise OSError(errno.EROFS, "Read-only file system")
        return real(path, flags, *a, **k)

    monkeypatch.setattr(os, "open", ro)
    with pytest.raises(ProtoOutputError) as e:
        sio.preflight(dirs=[tmp_path / "out"])
    assert e.value.exit_code == 73 and "read-only" in e.value.reason


def test_stale_temporaries_of_dead_writers_are_removed(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    stale = tmp_path / f".r.json.{dead.pid}-deadbeef.tmp"
    stale.write_text("half")
    live = tmp_path / f".r.json.{os.getpid()}-cafef00d.tmp"
    live.write_text("mine")
    other = tmp_path / ".r.json.abc.tmp"              # not our pattern: left alone
    other.write_text("?")
    write_file(tmp_path / "r.json", "{}")
    assert not stale.exists() and live.exists() and other.exists()


# ------------------------------------------------------------------ sets
def test_a_set_replaces_a_set_as_a_whole(tmp_path):
    out = tmp_path / "run"
    write_set(out, {"r.json": "1", "r-a.png": b"a", "r-b.png": b"b"})
    assert sio.is_set_folder(out)
    write_set(out, {"r.json": "2", "r-a.png": b"A"})
    assert sorted(p.name for p in out.iterdir() if p.name[0] != ".") == ["r-a.png", "r.json"]
    assert (out / "r.json").read_text() == "2"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_an_interrupted_set_leaves_the_old_set_and_no_temporary(tmp_path):
    out = tmp_path / "run"
    write_set(out, {"r.json": "old", "r-a.png": b"old"})

    def boom(path):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        write_set(out, {"r.json": "new", "r-a.png": boom})
    assert (out / "r.json").read_text() == "old" and (out / "r-a.png").read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_a_set_never_wipes_a_folder_it_did_not_write(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(ProtoOutputError) as e:
        write_set(tmp_path, {"r.json": "{}"})
    assert e.value.exit_code == 73 and (tmp_path / "notes.txt").read_text() == "mine"
    empty = tmp_path / "empty"
    empty.mkdir()
    write_set(empty, {"r.json": "{}"})
    with pytest.raises(ProtoOutputError) as e:
        write_set(empty, {"r.json": "{}"}, replace=False)
    assert "--force" in e.value.hint


def test_sigkill_mid_set_leaves_the_old_set_whole_and_the_next_run_cleans_up(tmp_path):
    out = tmp_path / "run"
    write_set(out, {"r.json": "old", "r-a.png": b"old"})
    child = textwrap.dedent(f"""
        import time
        from proto_ref.io import write_set
        def slow(path):
            open(path, "wb").write(b"half")
            print("writing", flush=True)
            time.sleep(30)
        write_set({str(out)!r}, {{"r.json": "new", "r-a.png": slow}})
    """)
    p = subprocess.Popen([sys.executable, "-c", child], stdout=subprocess.PIPE,
                         env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert p.stdout.readline() == b"writing\n"
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert (out / "r.json").read_text() == "old" and (out / "r-a.png").read_bytes() == b"old"
    assert len(list(tmp_path.iterdir())) == 2             # the dead writer's stage
    write_set(out, {"r.json": "newer"})
    assert [p.name for p in tmp_path.iterdir()] == ["run"]
    assert (out / "r.json").read_text() == "newer"


def test_a_file_added_to_a_set_folder_is_never_thrown_away(tmp_path):
    out = tmp_path / "run"
    write_set(out, {"r.json": "1"})
    (out / "notes.txt").write_text("mine")
    assert not sio.replaceable(out)
    with pytest.raises(ProtoOutputError):
        write_set(out, {"r.json": "2"})
    assert (out / "notes.txt").read_text() == "mine" and (out / "r.json").read_text() == "1"


def test_a_report_is_a_set_in_its_own_folder_and_shares_a_shared_one(tmp_path):
    from proto_ref.compare.report import Report

    rep = Report(data={"schema": 1})
    rep.json_text = lambda: "{}\n"
    out = tmp_path / "out"
    rep.write(out, plots=False, stem="a")
    assert sio.set_members(out) == ["a.json"]
    rep.write(out, plots=False, stem="a")                 # its own set: swapped whole
    rep.write(out, plots=False, stem="b")                 # another stem: shared, merged
    assert sorted(p.name for p in out.iterdir()) == [".proto-ref-set", "a.json", "b.json"]
