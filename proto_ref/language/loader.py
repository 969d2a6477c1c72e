"""Programs from text and files: the search path, library files, checks.

A name the expander cannot resolve (not local, not special, not a def, not
a primitive) is looked up as ``name.proto`` (``dir/name`` as
``dir/name.proto``) on the search path: the current directory, then the
``--path`` entries, then the bundled library (``language/library/``).
Loading a file declares all of its defs at once (so a def may use one
defined later in the same file, and two files may use each other's defs);
bodies are expanded afterwards. One check runs on the whole program at the
end: no def reaches itself (Proto has no recursion: the compiler inlines).
(An nbr may contain a call to a def that uses nbr: its argument is still a
local value, and each inner nbr is its own export.)

A name never reaches outside the search-path roots: absolute names, ``..``
and symlinks that resolve outside a root are refused with ProtoLoadError.
A file is opened once and what was opened is checked (its inode against
the path resolved inside the root), so no race reads outside the roots.
Files are read once per (resolved path, inode, mtime, size).
"""

from __future__ import annotations

import errno
import os
import stat
import sys
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from .core import Def, Program, children
from .errors import (ProtoFormError, ProtoLoadError, ProtoNameError, ProtoSyntaxError, Span,
                     remember_source)
from .expand import DefInfo, Expander
from .reader import read

LIBRARY = Path(__file__).resolve().parent / "library"

# (resolved path, device, inode) -> (mtime_ns, size, display name, forms, text)
_CACHE: dict[Path, tuple] = {}


@dataclass(frozen=True)
class Unit:
    """A loaded file before the "needs a main expression" rule: every def it
    reaches (dependency order), the names its own file defines, and its main
    expression (None when the file only defines functions)."""

    defs: tuple
    own: tuple
    main: object
    filename: str


def search_roots(path=()) -> list[Path]:
    """The current directory, the ``--path`` entries, the bundled library.

    A ``--path`` entry that is missing or not a directory is an error: a
    typo would otherwise silently fall through to the bundled library.
    """
    if isinstance(path, (str, bytes, os.PathLike)):
        path = (path,)
    for p in path:
        if not os.path.isdir(p):
            what = "does not exist" if not os.path.lexists(p) else "is not a directory"
            raise ProtoLoadError(f"search-path entry '{os.fsdecode(p)}' {what}",
                                 Span(os.fsdecode(p)), hint="check the --path argument")
    return [Path.cwd(), *(Path(os.fsdecode(p)) for p in path), LIBRARY]


def real_path(p: Path, span: Span) -> Path:
    """``p`` with every symlink resolved; a loop is a located ProtoLoadError."""
    real = Path(os.path.realpath(p))
    if os.path.islink(real):     # realpath stops where a loop starts
        raise ProtoLoadError(f"{display_name(p)} is a symlink loop", span)
    return real


def display_name(p: Path) -> str:
    try:
        rel = os.path.relpath(p)
    except ValueError:
        return str(p)
    return str(p) if rel.startswith("..") else rel


def decode(data: bytes, filename: str) -> str:
    """UTF-8 text of a file, or ProtoLoadError at the first bad byte."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        before = data[:e.start]
        line = before.count(b"\n") + 1
        col = e.start - (before.rfind(b"\n") + 1) + 1
        raise ProtoLoadError(f"file is not UTF-8 text (byte 0x{data[e.start]:02x})",
                             Span(filename, line, col, line, col + 1),
                             hint="save the file as UTF-8") from None


def _open_checked(p: Path, name: str, root: Path | None) -> tuple:
    """(fd, fstat, real path) of ``p``, opened once and then verified.

    With a ``root``, what was opened must be the file that ``p`` resolves
    to inside the root *now*: the resolved path is checked against the root
    and its inode against the open descriptor's, so a symlink flipped
    between the check and the open cannot make us read outside the roots.
    """
    fd = os.open(p, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        st = os.fstat(fd)
        real = real_path(p, Span(name))
        if root is not None:
            base = real_path(root, Span(name))
            if not real.is_relative_to(base):
                raise ProtoLoadError(f"{name} resolves to {real}, outside the search-path "
                                     f"root {base}", Span(name),
                                     hint="links out of the search path are refused")
            now = os.stat(real)
            if (now.st_dev, now.st_ino) != (st.st_dev, st.st_ino):
                raise ProtoLoadError(f"{name} changed while it was being opened", Span(name),
                                     hint="a link on the search path is being changed")
        return fd, st, real
    except BaseException:
        os.close(fd)
        raise


def read_file(p: Path, filename: str | None = None, root: Path | None = None) -> tuple:
    """(display name, forms) of a Proto file, cached by file, mtime and size.

    The file is opened once; the bytes parsed are the bytes of the file that
    was checked (see ``_open_checked``), and at most the program size limit.
    """
    from ..io.read import NotRegular, TooLarge, read_fd

    name = filename or display_name(p)
    try:
        fd, st, real = _open_checked(p, name, root)
        try:
            if not stat.S_ISREG(st.st_mode):
                raise ProtoLoadError(f"{name} is not a regular file", Span(name))
            key = (real, st.st_dev, st.st_ino)
            hit = _CACHE.get(key)
            if hit and hit[0] == st.st_mtime_ns and hit[1] == st.st_size and hit[2] == name:
                remember_source(name, hit[4])
                return name, hit[3]
            data = read_fd(fd, "program")
        finally:
            os.close(fd)
    except FileNotFoundError:
        raise ProtoLoadError(f"cannot open {name}: no such file", Span(name)) from None
    except TooLarge as e:
        raise ProtoLoadError(f"{name} is {e}", Span(name), hint=e.hint) from None
    except NotRegular:
        raise ProtoLoadError(f"{name} is not a regular file", Span(name)) from None
    except OSError as e:
        if e.errno == errno.ELOOP:
            raise ProtoLoadError(f"cannot open {name}: symlink loop", Span(name)) from None
        raise ProtoLoadError(f"cannot read {name}: {e.strerror or e}", Span(name)) from None
    text = decode(data, name)
    forms = read(text, name)
    _CACHE[key] = (st.st_mtime_ns, st.st_size, name, forms, text)
    return name, forms


def _relative_name(name: str, span: Span) -> Path:
    """The relative file path a library name denotes, refusing escapes."""
    if name.startswith(("/", "\\", "~")) or (len(name) > 1 and name[1] == ":"):
        raise ProtoLoadError(f"'{name}' is an absolute name; library names are relative "
                             "to the search path", span)
    parts = name.split("/")
    if any(part in ("", ".", "..") for part in parts) or "\\" in name:
        raise ProtoLoadError(f"'{name}' leaves the search path; library names cannot "
                             "contain '..', '.' or empty parts", span)
    return Path(*parts[:-1], parts[-1] + ".proto")


def find(name: str, span: Span, roots, exclude=frozenset()) -> tuple | None:
    """(candidate, root) for the file ``name`` denotes on the search path, or None.

    ``exclude`` holds resolved paths never to return: the program file
    itself, so ``examples/distance-to.proto`` run from ``examples/`` uses
    the library's ``distance-to`` rather than resolving the name to itself.
    This is a first look; ``read_file`` checks again what it opened.
    """
    rel = _relative_name(name, span)
    for root in roots:
        candidate = Path(root) / rel
        if not os.path.lexists(candidate):
            continue
        real = real_path(candidate, span)
        if real in exclude:
            continue
        base = real_path(Path(root), span)
        if not real.is_relative_to(base):
            raise ProtoLoadError(f"{candidate} resolves to {real}, outside the search-path "
                                 f"root {base}", span, hint="links out of the search path "
                                 "are refused")
        if not real.exists():
            raise ProtoLoadError(f"{candidate} is a broken link", span)
        return candidate, Path(root)
    return None


class Session:
    """One program being loaded: its namespace, the files read, the queue of
    def bodies still to expand, and why each file was loaded."""

    def __init__(self, path=(), main_file=None):
        self.roots = search_roots(path)
        self.exclude = frozenset([real_path(Path(main_file), Span(str(main_file)))]) \
            if main_file else frozenset()
        self.defs: dict[str, DefInfo] = {}
        self.aliases: dict[str, str] = {}   # dir/name -> name
        self.loaded: dict[Path, str] = {}   # resolved path -> display name
        self.origin: dict[str, str] = {}    # def name -> display file name
        self.pending: list[DefInfo] = []
        self.pending_loose: list = []
        self.expander = Expander(self.defs, on_unknown=self.load_name)

    # -- loading --------------------------------------------------------------

    def declare_file(self, forms, filename: str) -> list:
        before = set(self.defs)
        rest = self.expander.declare(forms)
        for n in self.defs.keys() - before:
            self.origin[n] = filename
            self.pending.append(self.defs[n])
        return rest

    def load_name(self, name: str, span: Span) -> str | None:
        """Load ``name.proto`` if it exists; the def name it now denotes, or None."""
        if name in self.aliases:
            return self.aliases[name]
        found = find(name, span, self.roots, self.exclude)
        if found is None:
            return None
        p, root = found
        key = real_path(p, span)
        if key not in self.loaded:
            try:
                fname, forms = read_file(p, root=root)
            except ProtoLoadError as e:
                if e.span.line == 0:     # a file-level problem: say where it was needed
                    raise ProtoLoadError(e.message, span, hint=e.hint) from None
                raise
            self.loaded[key] = fname
            # a library file's own expressions are checked later, never
            # in the middle of the expansion that asked for the file
            self.pending_loose.extend(self.declare_file(forms, fname))
        fname = self.loaded[key]
        short = name.rsplit("/", 1)[-1]
        for candidate in (name, short):
            if candidate in self.defs:
                self.aliases[name] = candidate
                return candidate
        raise ProtoNameError(f"{fname} was loaded for '{name}' but does not define it",
                             span, hint=f"add (def {short} (...) ...) to {fname}")

    def expand_loose(self, forms) -> list:
        """Expand non-definition forms (checked, then the caller keeps the last)."""
        out = []
        for f in forms:
            core, effects = self.expander.expand_main(f)
            out.append((core, effects))
        return out

    def expand_pending(self) -> None:
        while self.pending or self.pending_loose:
            if self.pending:
                info = self.pending.pop(0)
                self.expander.expand_def(info)
            else:
                self.expand_loose([self.pending_loose.pop(0)])

    # -- whole-program checks -----------------------------------------------------

    def check_recursion(self) -> None:
        """Every def reaching itself is an error naming the cycle and its files."""
        state: dict[str, int] = {}  # 1 = on the path, 2 = done
        for start in sorted(self.defs):
            if state.get(start):
                continue
            path = [start]
            iters = [iter(sorted(self.defs[start].effects.calls))]
            state[start] = 1
            while iters:
                nxt = next(iters[-1], None)
                if nxt is None:
                    state[path.pop()] = 2
                    iters.pop()
                elif state.get(nxt) == 1:
                    self._cycle_error(path[path.index(nxt):] + [nxt])
                elif not state.get(nxt) and nxt in self.defs:
                    state[nxt] = 1
                    path.append(nxt)
                    iters.append(iter(sorted(self.defs[nxt].effects.calls)))

    def _cycle_error(self, cycle) -> None:
        def where(n):
            return f"{n} ({self.defs[n].span})"
        chain = " → ".join(where(n) for n in cycle[:-1]) + f" → {cycle[-1]}"
        first = self.defs[cycle[0]]
        kind = "recursive definition" if len(cycle) == 2 else "mutually recursive definitions"
        raise ProtoFormError(f"{kind}: {chain}", first.span,
                             hint="Proto does not allow recursion: the compiler inlines every "
                             "function; use rep or letfed to iterate over time")

    def dependency_order(self, names) -> list:
        """Defs reachable from ``names``, callees before callers (acyclic)."""
        order, seen = [], set()
        for root in sorted(names) if isinstance(names, (set, dict)) else names:
            if root in seen or root not in self.defs:
                continue
            stack = [(root, iter(sorted(self.defs[root].effects.calls)))]
            seen.add(root)
            while stack:
                name, it = stack[-1]
                nxt = next(it, None)
                if nxt is None:
                    order.append(name)
                    stack.pop()
                elif nxt not in seen and nxt in self.defs:
                    seen.add(nxt)
                    stack.append((nxt, iter(sorted(self.defs[nxt].effects.calls))))
        return order

    # -- the whole pipeline ---------------------------------------------------------

    def unit(self, forms, filename: str) -> Unit:
        with recursion_headroom(forms[0].span if forms else Span(filename)):
            return self._unit(forms, filename)

    def _unit(self, forms, filename: str) -> Unit:
        if not forms:
            raise ProtoFormError("empty program: nothing to evaluate", Span(filename, 1, 1),
                                 hint="write an expression, e.g. (distance-to (sense 1))")
        rest = self.declare_file(forms, filename)
        own = tuple(n for n in self.defs)
        mains = self.expand_loose(rest)
        self.expand_pending()
        for info in self.defs.values():
            check_depth(info.core.body)
        for core, _ in mains:
            check_depth(core)
        self.check_recursion()
        if mains:
            main, effects = mains[-1]
            roots = sorted(effects.calls)
        else:
            main, roots = None, list(own)
        defs = tuple(self.defs[n].core for n in self.dependency_order(roots))
        return Unit(defs, own, main, filename)


# The deepest core expression handed on: n-ary and/or, case, cond and select
# expand to chains a few levels deep per argument, so a flat surface form can
# nest deeply in the core; the evaluators recurse per core level.
MAX_CORE_DEPTH = 2000


def check_depth(e) -> None:
    """ProtoFormError if ``e`` nests deeper than MAX_CORE_DEPTH (iteratively)."""
    stack = [(e, 1)]
    while stack:
        node, d = stack.pop()
        if d > MAX_CORE_DEPTH:
            raise ProtoFormError(f"expression expands to more than {MAX_CORE_DEPTH} nested "
                                 "core forms", node.span,
                                 hint="split long and/or/case/cond/select forms with let")
        stack.extend((c, d + 1) for c in children(node))


# Expansion recurses a few frames per surface level; the reader bounds the
# nesting (reader.MAX_DEPTH), and this limit leaves room for that bound.
# Printing a core tree (to_proto, pretty) needs the same room.
RECURSION_LIMIT = 10000


@contextmanager
def recursion_headroom(span: Span | None = None):
    """Run a recursive pass over a program with room for the depth bounds;
    a RecursionError all the same becomes a located ProtoSyntaxError."""
    old = sys.getrecursionlimit()
    sys.setrecursionlimit(max(old, RECURSION_LIMIT))
    try:
        yield
    except RecursionError:
        raise ProtoSyntaxError("program nested too deeply to expand", span or Span(),
                               hint="split deep expressions with let or def") from None
    finally:
        sys.setrecursionlimit(old)


def _require_main(unit: Unit, forms) -> Program:
    if unit.main is None:
        last = forms[-1].span
        raise ProtoFormError("no expression to evaluate: the program only defines functions",
                             Span(last.file, last.end_line, last.end_column),
                             hint="add an expression after the definitions, e.g. a call")
    return Program(unit.defs, unit.main, unit.filename, span=unit.main.span)


def source_unit(source: str, *, filename: str = "<expr>", path=()) -> tuple:
    """(Unit, forms) of Proto text, without requiring a main expression."""
    forms = read(source, filename)
    main_file = filename if filename.endswith(".proto") and os.path.isfile(filename) else None
    return Session(path, main_file).unit(forms, filename), forms


def file_unit(file, *, path=()) -> tuple:
    """(Unit, forms) of a Proto file, without requiring a main expression."""
    p = Path(file)
    name, forms = read_file(p, str(file))
    return Session(path, p).unit(forms, name), forms


def parse(source: str, *, filename: str = "<expr>", path=()) -> Program:
    """Read and expand Proto text into a core ``Program``.

    Args:
        source: Proto program text.
        filename: the name errors and spans use.
        path: extra search-path directories (after the current directory,
            before the bundled library).

    Raises:
        ProtoError: a located syntax, name, arity, form or load error.
    """
    unit, forms = source_unit(source, filename=filename, path=path)
    return _require_main(unit, forms)


def load(file, *, path=()) -> Program:
    """Read and expand a Proto file into a core ``Program`` (see ``parse``)."""
    unit, forms = file_unit(file, path=path)
    return _require_main(unit, forms)


def parse_expr_as_core(text: str, *, path=()):
    """The expanded main expression of ``text`` (a test convenience)."""
    return parse(text, path=path).main
