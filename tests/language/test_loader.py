"""The loader: search path, library files, caching, and refused escapes."""

import os
from pathlib import Path

import pytest

from proto_ref.language import loader
from proto_ref.language.core import Call, Lit, Prim, Var
from proto_ref.language.errors import (ProtoFormError, ProtoLoadError, ProtoNameError,
                                       ProtoSyntaxError)
from proto_ref.language.loader import LIBRARY, load, parse


@pytest.fixture
def cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def write(p: Path, text: str) -> Path:
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(text, encoding="utf-8")
    return p


def test_unknown_name_is_loaded_from_the_current_directory(cwd):
    write(cwd / "twice.proto", "(def twice (x) (* 2 x))")
    p = parse("(twice 3)")
    assert p.main == Call(Var("twice"), (Lit(3.0),))
    assert [d.name for d in p.defs] == ["twice"]
    assert p.defs[0].span.file == "twice.proto"


def test_dir_name_loads_dir_slash_name(cwd):
    write(cwd / "geo" / "half.proto", "(def half (x) (/ x 2))")
    p = parse("(geo/half 4)")
    assert p.main == Call(Var("half"), (Lit(4.0),))


def test_path_entries_come_after_the_current_directory(cwd, tmp_path_factory):
    extra = tmp_path_factory.mktemp("extra")
    write(extra / "k.proto", "(def k () 2)")
    write(cwd / "k.proto", "(def k () 1)")
    assert parse("(k)", path=(extra,)).defs[0].body == Lit(1.0)
    os.remove(cwd / "k.proto")
    assert parse("(k)", path=(str(extra),)).defs[0].body == Lit(2.0)


def test_bundled_library_is_last_on_the_path(cwd):
    assert (LIBRARY / "distance-to.proto").exists()
    p = parse("(distance-to (sense 1))")
    assert p.defs[-1].name == "distance-to"
    assert "library" in p.defs[-1].span.file
    write(cwd / "distance-to.proto", "(def distance-to (s) (mux s 0 1))")
    assert parse("(distance-to (sense 1))").defs[-1].body == Prim(
        "mux", (Var("s"), Lit(0.0), Lit(1.0)))


def test_a_library_file_may_define_helpers_and_use_later_defs(cwd):
    write(cwd / "outer.proto", "(def outer (x) (helper x))\n(def helper (x) (+ x 1))")
    p = parse("(outer 1)")
    assert [d.name for d in p.defs] == ["helper", "outer"]


def test_files_that_use_each_other_without_recursion_load(cwd):
    write(cwd / "a.proto", "(def a (x) (b x))\n(def a2 (x) (+ x 1))")
    write(cwd / "b.proto", "(def b (x) (a2 x))")
    assert [d.name for d in parse("(a 1)").defs] == ["a2", "b", "a"]


def test_recursion_across_files_names_the_chain_and_files(cwd):
    write(cwd / "a.proto", "(def a (x) (b x))")
    write(cwd / "b.proto", "(def b (x) (a x))")
    with pytest.raises(ProtoFormError) as info:
        parse("(a 1)")
    assert "mutually recursive" in info.value.message
    assert "a (a.proto:1:1) → b (b.proto:1:1) → a" in info.value.message


def test_a_file_that_does_not_define_its_name(cwd):
    write(cwd / "f.proto", "(def g () 1)")
    with pytest.raises(ProtoNameError) as info:
        parse("(f)")
    assert "f.proto was loaded for 'f' but does not define it" in info.value.message
    assert info.value.span.column == 2


def test_errors_inside_library_files_are_located_there(cwd):
    write(cwd / "bad.proto", "(def bad (x)\n  (+ x 3x))")
    with pytest.raises(ProtoSyntaxError) as info:
        parse("(bad 1)")
    assert str(info.value).startswith("bad.proto:2:8:")
    write(cwd / "bad2.proto", "(def bad2 (x)\n  (nope x))")
    with pytest.raises(ProtoNameError) as info:
        parse("(bad2 1)")
    assert str(info.value).startswith("bad2.proto:2:4:")


@pytest.mark.parametrize("name,what", [("../x", "leaves the search path"),
                                       ("a/../../x", "leaves the search path"),
                                       ("/etc/passwd", "absolute name"),
                                       ("a//b", "leaves the search path")])
def test_names_cannot_leave_the_search_path(cwd, name, what):
    write(cwd.parent / "x.proto", "(def x () 1)")
    with pytest.raises(ProtoLoadError) as info:
        parse(f"({name})")
    assert what in info.value.message and info.value.span.column == 2


def test_symlinks_out_of_a_root_are_refused(cwd, tmp_path_factory):
    outside = tmp_path_factory.mktemp("outside")
    write(outside / "evil.proto", "(def evil () 1)")
    os.symlink(outside / "evil.proto", cwd / "evil.proto")
    with pytest.raises(ProtoLoadError) as info:
        parse("(evil)")
    assert "outside the search-path root" in info.value.message


def test_symlinks_inside_a_root_are_followed(cwd):
    write(cwd / "real" / "inner.proto", "(def inner () 1)")
    os.symlink(cwd / "real" / "inner.proto", cwd / "inner.proto")
    assert parse("(inner)").defs[0].name == "inner"


def test_broken_link_and_directory_are_load_errors(cwd):
    os.symlink(cwd / "missing.proto", cwd / "gone.proto")
    with pytest.raises(ProtoLoadError, match="broken link"):
        parse("(gone)")
    (cwd / "adir.proto").mkdir()
    with pytest.raises(ProtoLoadError, match="not a regular file"):
        parse("(adir)")


def test_unreadable_library_file(cwd, monkeypatch):
    write(cwd / "locked.proto", "(def locked () 1)")
    real = os.open

    def deny(path, *a, **k):
        if Path(path).name == "locked.proto":
            raise PermissionError(13, "Permission denied")
        return real(path, *a, **k)
    monkeypatch.setattr(os, "open", deny)
    with pytest.raises(ProtoLoadError, match="cannot read locked.proto: Permission denied"):
        parse("(locked)")


def test_non_utf8_files_are_load_errors_at_the_bad_byte(cwd):
    (cwd / "latin.proto").write_bytes(b"(def latin ()\n  'caf\xe9)")
    with pytest.raises(ProtoLoadError) as info:
        parse("(latin)")
    e = info.value
    assert "not UTF-8" in e.message and (e.span.line, e.span.column) == (2, 7)
    with pytest.raises(ProtoLoadError):
        load(cwd / "latin.proto")


def test_missing_main_file(cwd):
    with pytest.raises(ProtoLoadError, match="no such file"):
        load(cwd / "nope.proto")


def test_empty_program_and_defs_only_program(cwd):
    with pytest.raises(ProtoFormError, match="empty program"):
        parse("; only a comment\n")
    with pytest.raises(ProtoFormError, match="only defines functions"):
        parse("(def f () 1)")
    unit, _ = loader.source_unit("(def f () 1)")
    assert unit.main is None and [d.name for d in unit.defs] == ["f"]


def test_load_reads_a_file_and_caches_by_mtime(cwd):
    f = write(cwd / "prog.proto", "(def f () 1)\n(f)")
    p = load(f)
    assert p.filename == str(f) and p.main == Call(Var("f"))
    assert load(f) == p
    write(f, "(def f () 22)\n(f)")
    os.utime(f, ns=(1, 10**9 * 5))
    assert load(f).defs[0].body == Lit(22.0)


def test_every_bundled_library_file_checks_clean(cwd):
    files = sorted(LIBRARY.glob("**/*.proto"))
    assert files, "the bundled library is empty"
    for f in files:
        unit, _ = loader.file_unit(f)
        assert unit.defs, f


def test_deepest_readable_ifs_expand_and_print():
    from proto_ref.language.core import to_proto
    from proto_ref.language.loader import recursion_headroom
    from proto_ref.language.reader import MAX_DEPTH
    deepest = parse("(if 1 " * MAX_DEPTH + "2" + " 3)" * MAX_DEPTH)
    with recursion_headroom():
        assert to_proto(deepest).count("(mux") == MAX_DEPTH
    # printed core nests ~3 levels per if, so the round trip holds below a third
    n = MAX_DEPTH // 4
    p = parse("(if 1 " * n + "2" + " 3)" * n)
    assert parse(to_proto(p)) == p


def test_long_and_chains_are_bounded_not_recursion_errors():
    with pytest.raises(ProtoFormError, match="more than 2000 nested core forms"):
        parse("(or " + "(sense 1) " * 1000 + ")")
    with pytest.raises((ProtoFormError, ProtoSyntaxError)):
        parse("(let ((x (and " + "1 " * 5000 + "))) x)")
    assert parse("(and " + "1 " * 300 + ")").main is not None


def test_long_lines_show_a_window_around_the_error():
    with pytest.raises(ProtoSyntaxError) as info:
        parse("(tup " + "1 " * 500 + "3x)")
    caret = info.value.caret()
    src, marks = caret.splitlines()
    assert len(src) < 200 and src.strip().startswith("...")
    assert src[marks.index("^"):].startswith("3x")


def test_a_program_file_never_resolves_a_name_to_itself(tmp_path, monkeypatch):
    """examples/distance-to.proto run from its own folder uses the library def."""
    from proto_ref.language.loader import load

    (tmp_path / "distance-to.proto").write_text("(distance-to (sense 1))\n")
    monkeypatch.chdir(tmp_path)
    program = load("distance-to.proto")
    assert program.lookup("distance-to") is not None


# ------------------------------------------------------------------ issue 16
def _flippable(cwd, tmp_path_factory):
    """lib/f.proto -> inside.proto (in the root); outside.proto is elsewhere."""
    out = tmp_path_factory.mktemp("outside")
    write(out / "f.proto", "(def f () 666)")
    write(cwd / "inside.proto", "(def f () 1)")
    link = cwd / "f.proto"
    link.symlink_to(cwd / "inside.proto")
    return link, cwd / "inside.proto", out / "f.proto"


def _flip(link, to):
    tmp = link.with_name(".flip")
    tmp.symlink_to(to)
    os.replace(tmp, link)


def test_a_link_flipped_out_after_the_check_is_never_read(cwd, tmp_path_factory,
                                                          monkeypatch):
    link, inside, outside = _flippable(cwd, tmp_path_factory)
    real_find = loader.find

    def find_then_flip(*a, **k):
        got = real_find(*a, **k)        # the check sees the inside file
        _flip(link, outside)            # ... and the attacker moves the link
        return got

    monkeypatch.setattr(loader, "find", find_then_flip)
    with pytest.raises(ProtoLoadError, match="outside the search-path root"):
        parse("(f)")


def test_a_link_flipped_back_after_the_open_is_caught_by_its_inode(cwd, tmp_path_factory,
                                                                   monkeypatch):
    link, inside, outside = _flippable(cwd, tmp_path_factory)
    real_open = os.open

    def open_between_flips(path, *a, **k):
        if Path(path) == link:
            _flip(link, outside)
            try:
                return real_open(path, *a, **k)
            finally:
                _flip(link, inside)
        return real_open(path, *a, **k)

    monkeypatch.setattr(os, "open", open_between_flips)
    with pytest.raises(ProtoLoadError, match="changed while it was being opened"):
        parse("(f)")


def test_a_racing_link_never_reads_outside_the_root(cwd, tmp_path_factory):
    import threading

    link, inside, outside = _flippable(cwd, tmp_path_factory)
    stop = threading.Event()

    def flipper():
        while not stop.is_set():
            _flip(link, outside)
            _flip(link, inside)

    t = threading.Thread(target=flipper)
    t.start()
    try:
        for _ in range(150):
            loader._CACHE.clear()
            try:
                assert parse("(f)").defs[0].body == Lit(1.0)
            except ProtoLoadError:
                pass
    finally:
        stop.set()
        t.join()


def test_a_symlink_loop_on_the_path_is_a_located_load_error(cwd):
    (cwd / "a.proto").symlink_to(cwd / "b.proto")
    (cwd / "b.proto").symlink_to(cwd / "a.proto")
    with pytest.raises(ProtoLoadError, match="symlink loop") as e:
        parse("(+ 1 (a))")
    assert (e.value.span.line, e.value.span.column) == (1, 7)
    with pytest.raises(ProtoLoadError, match="symlink loop"):
        load(cwd / "a.proto")


def test_a_missing_path_entry_is_an_error_not_ignored(cwd):
    with pytest.raises(ProtoLoadError, match="'nope' does not exist"):
        parse("(+ 1 2)", path=("nope",))
    write(cwd / "file", "")
    with pytest.raises(ProtoLoadError, match="not a directory"):
        parse("(+ 1 2)", path=[str(cwd / "file")])


def test_a_path_given_as_one_string_is_one_entry(cwd):
    write(cwd / "lib" / "k.proto", "(def k () 2)")
    assert parse("(k)", path=str(cwd / "lib")).defs[0].body == Lit(2.0)


def test_a_fifo_library_file_is_refused_without_hanging(cwd):
    os.mkfifo(cwd / "pipe.proto")
    with pytest.raises(ProtoLoadError, match="not a regular file"):
        parse("(pipe)")


def test_program_files_over_the_size_limit_are_refused_with_the_knob(cwd, monkeypatch):
    monkeypatch.setenv("PROTO_REF_MAX_PROGRAM_BYTES", "100")
    big = write(cwd / "big.proto", "(+ 1 2)" + " " * 200)
    with pytest.raises(ProtoLoadError, match="larger than 100 bytes") as e:
        load(big)
    assert "PROTO_REF_MAX_PROGRAM_BYTES" in e.value.hint
