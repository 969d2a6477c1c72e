"""Safe writes: every file proto-ref produces goes through here.

Rules (issue 16):

- A non-regular file is never replaced. A character device or a FIFO is
  written *into* (``--json /dev/null``, ``--json /dev/stdout`` work and
  ``/dev/null`` stays a device); a block device, socket or directory where
  a file should go is refused.
- A symlink is followed to its final target, which is replaced atomically;
  the link itself is left as it is. A symlink loop is refused.
- ``preflight`` checks that each output location can be created *before*
  a long run, so a typo in ``-o`` costs nothing.
- A single file is written to a temporary file beside it, flushed,
  fsynced and ``os.replace``d: a reader sees the old file or the new one.
- A set of files (a report: JSON, PNGs, HTML) is written into a temporary
  folder beside its target folder and moved into place as a whole (an
  atomic exchange where the kernel has one), so a reader never sees new
  figures beside an old JSON.
- Temporaries carry the writer's pid; ones whose writer is gone (SIGKILL)
  are removed by the next write in that place.
- Failures raise ``ProtoOutputError`` naming the path and the reason, with
  the sysexits code: 73 (cannot create) or 74 (input/output error).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import os
import re
import secrets
import shutil
import stat
from pathlib import Path
from typing import Callable, Iterable, Mapping, Union

from ..language.errors import ProtoError, Span
from .process import process_alive

EX_CANTCREAT, EX_IOERR = 73, 74

Data = Union[bytes, str]
# a set's member: the bytes, or a callable writing the file at the given path
# (for writers that only take a path, such as an animation writer)
Member = Union[Data, Callable[[Path], None]]

SET_MARKER = ".proto-ref-set"

# errno values that mean "the place cannot hold a new file" (73); every
# other OSError while writing is an input/output error (74).
_CANNOT_CREATE = {errno.EACCES, errno.EPERM, errno.EROFS, errno.EISDIR, errno.ENOTDIR,
                  errno.EEXIST, errno.ENOENT, errno.ELOOP, errno.ENAMETOOLONG, errno.ENXIO,
                  errno.ETXTBSY}

_TMP = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)-[0-9a-f]{8}\.(?:tmp|old)(?:\.\w+)?$")


class ProtoOutputError(ProtoError):
    """An output that cannot be written: names the path and the reason.

    ``exit_code`` is 73 (cannot create) or 74 (input/output error).
    """

    def __init__(self, path, reason: str, exit_code: int = EX_CANTCREAT,
                 hint: str | None = None):
        super().__init__(f"cannot write '{path}': {reason}", Span(str(path)), hint=hint)
        self.path = str(path)
        self.reason = reason
        self.exit_code = exit_code


def _from_oserror(path, e: OSError) -> ProtoOutputError:
    code = EX_CANTCREAT if e.errno in _CANNOT_CREATE else EX_IOERR
    reason = e.strerror or type(e).__name__
    return ProtoOutputError(path, reason[:1].lower() + reason[1:], code)


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symlink")):
        if test(mode):
            return name
    return "not a regular file"


def _streams(mode: int) -> bool:
    """A target written into rather than replaced."""
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)


# ------------------------------------------------------------------ targets
def resolve(path) -> Path:
    """The file a write to ``path`` lands in: symlinks followed to the end.

    Raises ``ProtoOutputError`` (73) for a loop or for a target that is a
    directory, block device or socket.
    """
    p = Path(os.path.abspath(os.fspath(path)))
    target = Path(os.path.realpath(p))
    if os.path.islink(target):      # realpath stops where a loop starts
        raise ProtoOutputError(path, "symlink loop", EX_CANTCREAT)
    try:
        st = os.stat(target)
    except FileNotFoundError:
        return target
    except OSError as e:
        raise _from_oserror(path, e) from None
    if not stat.S_ISREG(st.st_mode) and not _streams(st.st_mode):
        raise ProtoOutputError(
            path, f"it is {_kind(st.st_mode)}, not a regular file; proto-ref never "
            "replaces one", EX_CANTCREAT, hint="choose a file name")
    return target


def _nearest_dir(d: Path) -> Path:
    """The nearest existing ancestor of ``d`` (or ``d``); it must be a directory."""
    while not os.path.lexists(d):
        if d.parent == d:
            break
        d = d.parent
    return d


def _probe_dir(d: Path, shown) -> None:
    """Creating a file in ``d`` works (a real create: os.access misses ACLs,
    root on read-only mounts and full inode tables)."""
    if not d.is_dir():
        raise ProtoOutputError(shown, f"'{d}' is not a directory", EX_CANTCREAT)
    probe = d / _tmp_name(".probe", "tmp")
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise _from_oserror(shown, e) from None


def preflight_file(path) -> Path:
    """Check before a run that ``path`` can be written; returns its target."""
    target = resolve(path)
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    if st is not None and _streams(st.st_mode):
        if not os.access(target, os.W_OK):
            raise ProtoOutputError(path, "permission denied", EX_CANTCREAT)
        return target
    _probe_dir(_nearest_dir(target.parent), path)
    if st is not None and not os.access(target, os.W_OK) and os.geteuid() != 0:
        # replacing works in a writable folder, but a read-only file says
        # its owner wants it kept
        raise ProtoOutputError(path, "the file is read-only", EX_CANTCREAT)
    return target


def preflight_dir(path) -> Path:
    """Check before a run that a folder can be created (or written) at ``path``."""
    p = Path(os.path.abspath(os.fspath(path)))
    target = Path(os.path.realpath(p))
    if os.path.islink(target):
        raise ProtoOutputError(path, "symlink loop", EX_CANTCREAT)
    if os.path.lexists(target) and not target.is_dir():
        raise ProtoOutputError(path, "it exists and is not a directory", EX_CANTCREAT)
    base = target if target.is_dir() else _nearest_dir(target.parent)
    _probe_dir(base, path)
    return target


def preflight(files: Iterable = (), dirs: Iterable = ()) -> None:
    """Check every output location before the run (raises the first failure)."""
    for d in dirs:
        if d is not None:
            preflight_dir(d)
    for f in files:
        if f is not None:
            preflight_file(f)


# ------------------------------------------------------------------ temporaries
def _tmp_name(name: str, suffix: str, ext: str = "") -> str:
    """``.NAME.PID-XXXXXXXX.tmp[.ext]``: the pid lets a later run tell a
    dead writer's leftovers from a live writer's work; ``ext`` keeps the
    extension for writers that pick a format by it."""
    return f".{name}.{os.getpid()}-{secrets.token_hex(4)}.{suffix}{ext}"


def _alive(pid: int) -> bool:
    return pid == os.getpid() or process_alive(pid)


def clean_stale(folder, name: str | None = None) -> list[Path]:
    """Remove temporaries in ``folder`` left by writers that are gone.

    Only names of our own pattern (``.NAME.PID-XXXXXXXX.tmp|old``) whose
    PID is not running are touched; ``name`` narrows to one target.
    """
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for e in entries:
        m = _TMP.match(e.name)
        if not m or (name is not None and m["name"] != name) or _alive(int(m["pid"])):
            continue
        try:
            if e.is_dir(follow_symlinks=False):
                shutil.rmtree(e.path)
            else:
                os.unlink(e.path)
            removed.append(Path(e.path))
        except OSError:
            pass
    return removed


def _fsync_dir(d: Path) -> None:
    try:
        fd = os.open(d, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# ------------------------------------------------------------------ one file
def _raw(data: Data) -> bytes:
    return data.encode("utf-8") if isinstance(data, str) else bytes(data)


def _write_into(target: Path, raw: bytes, shown) -> None:
    """Write into a character device or FIFO without replacing it."""
    flags = os.O_WRONLY | getattr(os, "O_NOCTTY", 0)
    if stat.S_ISFIFO(os.stat(target).st_mode):
        flags |= os.O_NONBLOCK        # no reader: ENXIO now, not a hang
    try:
        fd = os.open(target, flags)
    except OSError as e:
        if e.errno == errno.ENXIO:
            raise ProtoOutputError(shown, "the FIFO has no reader", EX_CANTCREAT) from None
        raise _from_oserror(shown, e) from None
    try:
        os.set_blocking(fd, True)
        view = memoryview(raw)
        while view:
            n = os.write(fd, view)
            view = view[n:]
    except OSError as e:
        raise _from_oserror(shown, e) from None
    finally:
        os.close(fd)


def write_file(path, data: Data) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path`` as given.

    Raises ``ProtoOutputError`` (73/74) with the path and the reason; on any
    failure or interruption the old file is intact and no temporary is left.
    """
    target = resolve(path)
    try:
        st = os.stat(target)
    except FileNotFoundError:
        st = None
    raw = _raw(data)
    if st is not None and _streams(st.st_mode):
        _write_into(target, raw, path)
        return Path(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise _from_oserror(path, e) from None
    clean_stale(target.parent, target.name)
    tmp = target.parent / _tmp_name(target.name, "tmp")
    mode = stat.S_IMODE(st.st_mode) if st is not None else 0o666 & ~_umask()

    def fill(tmp):
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        try:
            os.fchmod(fd, mode)
            view = memoryview(raw)
            while view:
                view = view[os.write(fd, view):]
            os.fsync(fd)
        finally:
            os.close(fd)

    _swap_in(tmp, target, path, fill)
    _fsync_dir(target.parent)
    return Path(path)


def _swap_in(tmp: Path, target: Path, path, fill: Callable[[Path], None]) -> None:
    """``fill(tmp)``, then move ``tmp`` over ``target`` in one rename. On any
    failure or interruption the temporary goes and the old target stays; an
    OSError becomes the output error naming ``path``."""
    try:
        fill(tmp)
        os.replace(tmp, target)
    except BaseException as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(e, OSError):
            raise _from_oserror(path, e) from None
        raise


# ------------------------------------------------------------------ a set
def _libc_exchange():
    """renameat2(RENAME_EXCHANGE) where the C library has it (Linux), else None."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                   ctypes.c_uint]
    fn.restype = ctypes.c_int
    return fn


_AT_FDCWD, _RENAME_EXCHANGE = -100, 2
_EXCHANGE = _libc_exchange()


def _exchange(a: Path, b: Path) -> bool:
    """Swap two existing paths atomically; False where unsupported."""
    if _EXCHANGE is None:
        return False
    r = _EXCHANGE(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if r == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(a))


def is_set_folder(folder) -> bool:
    """A folder written as a whole by ``write_set`` (it may be replaced)."""
    return os.path.isfile(os.path.join(folder, SET_MARKER))


def set_members(folder) -> list[str] | None:
    """The names a set folder's marker lists (None if it is not a set folder)."""
    try:
        with open(os.path.join(folder, SET_MARKER), encoding="utf-8") as f:
            return [ln.rstrip("\n") for ln in f.readlines()[1:] if ln.strip()]
    except (OSError, UnicodeDecodeError):
        return None


def replaceable(folder) -> bool:
    """``write_set`` may replace ``folder``: it is missing, empty, or a set
    folder holding nothing but its own members (a file someone added since
    is never thrown away)."""
    if not os.path.lexists(folder):
        return True
    if not os.path.isdir(folder):
        return False
    names = {e.name for e in os.scandir(folder)}
    if not names:
        return True
    members = set_members(folder)
    return members is not None and names <= set(members) | {SET_MARKER}


def _fill(stage: Path, files: Mapping[str, Member]) -> None:
    for name, member in files.items():
        if not name or "/" in name or name in (".", "..") or name == SET_MARKER:
            raise ValueError(f"bad file name in a set: {name!r}")
        dest = stage / name
        if callable(member):
            member(dest)
        else:
            with open(dest, "wb") as f:
                f.write(_raw(member))
                f.flush()
                os.fsync(f.fileno())
    (stage / SET_MARKER).write_text(
        "written as a whole by proto-ref; this folder is replaced on the next run\n"
        + "".join(f"{n}\n" for n in files))


def write_set(folder, files: Mapping[str, Member], *, replace: bool = True) -> list[Path]:
    """Write ``files`` (name -> bytes, str or ``callable(path)``) as the folder ``folder``.

    The members are written in the order given (put the JSON first) into a
    temporary folder beside ``folder``, then moved into place as a whole.
    An existing ``folder`` is replaced only when ``replace`` and it is a set
    folder written here before, or empty; a folder with other content is
    refused (73), so ``-o .`` never wipes a working directory.

    Returns the written paths, in order.
    """
    shown = folder
    target = preflight_dir(folder)
    exists = target.is_dir()
    if exists:
        if not replace:
            raise ProtoOutputError(shown, "it already exists", EX_CANTCREAT,
                                   hint="pass --force to replace it")
        if not replaceable(target):
            raise ProtoOutputError(
                shown, "it exists and holds files proto-ref did not write as one set",
                EX_CANTCREAT, hint="choose a new or empty folder")
    parent = target.parent
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise _from_oserror(shown, e) from None
    clean_stale(parent, target.name)
    stage = parent / _tmp_name(target.name, "tmp")
    try:
        stage.mkdir(mode=0o777)
        _fill(stage, files)
        _fsync_dir(stage)
        if not exists:
            os.rename(stage, target)
        elif _exchange(stage, target):
            shutil.rmtree(stage)              # stage now holds the old set
        else:                                 # no atomic swap: old set aside first
            old = parent / _tmp_name(target.name, "old")
            os.rename(target, old)
            os.rename(stage, target)
            shutil.rmtree(old, ignore_errors=True)
    except BaseException as e:
        shutil.rmtree(stage, ignore_errors=True)
        if isinstance(e, OSError):
            raise _from_oserror(shown, e) from None
        raise
    _fsync_dir(parent)
    return [Path(shown) / n for n in files]


def write_folder(folder, files: Mapping[str, Member]) -> list[Path]:
    """``write_set`` when ``folder`` may be replaced as a whole (new, empty, or
    a set holding only its own members), else ``write_many`` into it."""
    if replaceable(folder):
        return write_set(folder, files)
    return write_many(folder, files)


def write_many(folder, files: Mapping[str, Member]) -> list[Path]:
    """Write ``files`` into a shared ``folder``, each atomically, in order.

    For folders that hold other things too (a shared output directory); a
    reader may see some new members beside old ones, so prefer ``write_set``
    with a folder of its own.
    """
    out = []
    for name, member in files.items():
        dest = Path(folder) / name
        if callable(member):
            out.append(_write_via(dest, member))
        else:
            out.append(write_file(dest, member))
    return out


def _write_via(path, writer: Callable[[Path], None]) -> Path:
    """Atomic write of a file that ``writer(tmp_path)`` produces."""
    target = resolve(path)
    if os.path.exists(target) and not os.path.isfile(target):
        raise ProtoOutputError(path, "it is not a regular file; proto-ref never replaces "
                               "one", EX_CANTCREAT)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise _from_oserror(path, e) from None
    clean_stale(target.parent, target.name)
    tmp = target.parent / _tmp_name(target.name, "tmp", target.suffix)

    def fill(tmp):
        writer(tmp)
        os.chmod(tmp, 0o666 & ~_umask())

    _swap_in(tmp, target, path, fill)
    return Path(path)
