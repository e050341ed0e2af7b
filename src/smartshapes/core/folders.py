"""Whole saves of folders: a new version is built beside the target and swapped in by one rename.

A folder save (a waterfall build, an output sequence, a set of variations) writes every file into
a hidden sibling ``.NAME.<pid>.<random>.tmp``; only when all of them are written and flushed is
the folder swapped in:

* the target does not exist yet: one ``rename(tmp, NAME)``;
* it exists: one ``renameat2(tmp, NAME, RENAME_EXCHANGE)`` (Linux >= 3.15; ``renamex_np`` with
  ``RENAME_SWAP`` on macOS), which exchanges the two names atomically -- ``NAME`` is the new
  version, the hidden name holds the old one, which is then deleted.

So a crash or a SIGKILL at any point leaves ``NAME`` either the old version or the new one, whole,
never a mix and never missing. Where the exchange is not available (other systems, a filesystem
without it) the fallback is two renames (``NAME`` -> ``.NAME.<pid>.<random>.old``, ``tmp`` ->
``NAME``); a crash between them leaves ``NAME`` missing, and the next save (or
:func:`recover_folder`) puts the old version back first.

Temporaries of crashed saves -- ``.NAME.<pid>.<random>.tmp`` / ``.old`` files and folders whose
process is gone, and the pid-less ``.NAME.<hex>.tmp`` of older versions once they are ten
minutes old -- are removed by the next save of ``NAME`` (:func:`remove_stale`).
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import errno
import os
import platform
import re
import shutil
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

from smartshapes.errors import BadFile, MissingFile

__all__ = ["atomic_folder", "swap_in", "exchange_supported", "remove_stale", "recover_folder", "temp_name", "is_temp_folder"]

PathLike = str | os.PathLike[str]

#: pid-less temporaries (older smartshapes versions) are stale after this many seconds
LEGACY_STALE_SECONDS = 600.0

_TEMP = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.(?P<rand>[0-9a-f]{6,32})\.(?P<kind>tmp|old)$")
_LEGACY = re.compile(r"^\.(?P<name>.+)\.(?P<rand>[0-9a-f]{10,12})\.(?P<kind>tmp|old)$")


def temp_name(name: str, kind: str = "tmp") -> str:
    """``.NAME.<pid>.<random>.<kind>``: the hidden sibling a save writes (``kind`` tmp or old)."""
    return f".{name}.{os.getpid()}.{uuid.uuid4().hex[:12]}.{kind}"


def is_temp_folder(path: PathLike) -> bool:
    """True for a folder named like one of our temporaries (writes inside it need no stale scan)."""
    return bool(_TEMP.match(Path(path).name))


# ------------------------------------------------------------------------------------------
# The exchange
# ------------------------------------------------------------------------------------------

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2  # linux/fs.h
_RENAME_SWAP = 2  # macOS stdio.h
_SYS_RENAMEAT2 = {
    "x86_64": 316,
    "amd64": 316,
    "aarch64": 276,
    "arm64": 276,
    "riscv64": 276,
    "i386": 353,
    "i686": 353,
    "armv7l": 382,
    "ppc64le": 357,
    "ppc64": 357,
    "s390x": 347,
    "loongarch64": 276,
}
_libc = None
_unsupported = False


def _lib():
    global _libc
    if _libc is None:
        try:
            _libc = ctypes.CDLL(None, use_errno=True)
        except OSError:
            _libc = False
    return _libc or None


def _exchange(a: Path, b: Path) -> None:
    """Atomically exchange the names ``a`` and ``b`` (both must exist); OSError(ENOSYS/EINVAL) if impossible."""
    libc = _lib()
    fa, fb = os.fsencode(a), os.fsencode(b)
    if libc is None:
        raise OSError(errno.ENOSYS, "no C library")
    if sys.platform.startswith("linux"):
        fn = getattr(libc, "renameat2", None)
        if fn is not None:
            fn.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
            rc = fn(_AT_FDCWD, fa, _AT_FDCWD, fb, _RENAME_EXCHANGE)
        else:
            nr = _SYS_RENAMEAT2.get(platform.machine().lower())
            if nr is None:
                raise OSError(errno.ENOSYS, "renameat2 is not available")
            rc = libc.syscall(
                ctypes.c_long(nr),
                ctypes.c_int(_AT_FDCWD),
                ctypes.c_char_p(fa),
                ctypes.c_int(_AT_FDCWD),
                ctypes.c_char_p(fb),
                ctypes.c_uint(_RENAME_EXCHANGE),
            )
    elif sys.platform == "darwin":
        fn = getattr(libc, "renamex_np", None)
        if fn is None:
            raise OSError(errno.ENOSYS, "renamex_np is not available")
        fn.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_uint]
        rc = fn(fa, fb, _RENAME_SWAP)
    else:
        raise OSError(errno.ENOSYS, "no atomic exchange on this system")
    if rc != 0:
        err = ctypes.get_errno()
        raise OSError(err, os.strerror(err), os.fspath(b))


def exchange_supported(folder: PathLike) -> bool:
    """Whether two names in ``folder`` can be exchanged atomically (tried on two scratch entries)."""
    d = Path(folder)
    a, b = d / temp_name("probe-a"), d / temp_name("probe-b")
    try:
        a.mkdir()
        b.mkdir()
        _exchange(a, b)
        return True
    except OSError:
        return False
    finally:
        for x in (a, b):
            with contextlib.suppress(OSError):
                x.rmdir()


def _fsync_dir(d: Path) -> None:
    if hasattr(os, "O_DIRECTORY"):
        with contextlib.suppress(OSError):
            fd = os.open(d, os.O_RDONLY | os.O_DIRECTORY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p, ignore_errors=True)
    else:
        with contextlib.suppress(OSError):
            p.unlink()


def swap_in(new: PathLike, target: PathLike) -> None:
    """Replace ``target`` by the folder ``new`` in one atomic step (see the module docstring).

    ``new`` must be a sibling of ``target`` (same filesystem). Afterwards ``new`` no longer exists
    and the old version of ``target`` is deleted.
    """
    global _unsupported
    new, target = Path(new), Path(target)
    parent = target.parent if str(target.parent) else Path(".")
    _fsync_dir(new)
    if not os.path.lexists(target):
        try:
            os.rename(new, target)
            _fsync_dir(parent)
            return
        except OSError as e:
            if e.errno not in (errno.EEXIST, errno.ENOTEMPTY, errno.EISDIR):
                raise
            # created meanwhile: fall through to the exchange
    if target.is_symlink() or not target.is_dir():
        raise BadFile(target, "exists and is not a folder", "remove it or choose another output folder")
    if not _unsupported:
        try:
            _exchange(new, target)  # target is now the new version, `new` names the old one
            _fsync_dir(parent)
            _remove(new)
            return
        except OSError as e:
            if e.errno not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EPERM):
                raise
            _unsupported = True
    old = parent / temp_name(target.name, "old")
    os.rename(target, old)  # fallback: two renames; recover_folder() repairs a crash between them
    os.rename(new, target)
    _fsync_dir(parent)
    _remove(old)


# ------------------------------------------------------------------------------------------
# Stale temporaries
# ------------------------------------------------------------------------------------------


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True
    return True


def _stale_entries(parent: Path, name: str) -> list[tuple[Path, str, float]]:
    """``(path, kind, mtime)`` of the temporaries of ``name`` in ``parent`` left by dead processes."""
    out: list[tuple[Path, str, float]] = []
    prefix = f".{name}."
    now = time.time()
    try:
        it = os.scandir(parent)
    except OSError:
        return out
    with it:
        for e in it:
            if not e.name.startswith(prefix):
                continue
            m = _TEMP.match(e.name)
            try:
                mtime = e.stat(follow_symlinks=False).st_mtime
            except OSError:
                continue
            if m and m["name"] == name:
                if not _alive(int(m["pid"])):
                    out.append((Path(e.path), m["kind"], mtime))
                continue
            m = _LEGACY.match(e.name)
            if m and m["name"] == name and now - mtime > LEGACY_STALE_SECONDS:
                out.append((Path(e.path), m["kind"], mtime))
    return out


def recover_folder(target: PathLike) -> bool:
    """If ``target`` is missing but a crashed two-rename swap left its old version aside, put it back.

    Returns True when something was restored.
    """
    target = Path(target)
    if os.path.lexists(target):
        return False
    parent = target.parent if str(target.parent) else Path(".")
    olds = sorted(
        (p for p, kind, _ in _stale_entries(parent, target.name) if kind == "old" and p.is_dir()), key=lambda p: p.stat().st_mtime, reverse=True
    )
    if not olds:
        return False
    os.rename(olds[0], target)
    return True


def remove_stale(target: PathLike) -> int:
    """Remove the temporaries of crashed saves of ``target`` (after :func:`recover_folder`); returns how many."""
    target = Path(target)
    parent = target.parent if str(target.parent) else Path(".")
    recover_folder(target)
    n = 0
    for p, _, _ in _stale_entries(parent, target.name):
        _remove(p)
        n += 1
    return n


# ------------------------------------------------------------------------------------------
# The context manager
# ------------------------------------------------------------------------------------------


@contextlib.contextmanager
def atomic_folder(target: PathLike, *, carry: Callable[[str], bool] | None = None) -> Iterator[Path]:
    """Build a new version of the folder ``target`` and swap it in whole, or not at all.

    Yields a fresh hidden sibling folder to write into. On a clean exit it replaces ``target``
    in one atomic step (:func:`swap_in`); if the body raises (or the process dies) ``target`` is
    untouched and the temporary folder is removed (by the next save, after a SIGKILL).

    Parameters
    ----------
    target : path
        The folder to (re)write; its parent must exist.
    carry : callable(name) -> bool, optional
        Files of the current ``target`` (top level) to keep in the new version: each one for which
        ``carry(name)`` is true is copied into the new folder before the body runs (copied, not
        hard-linked, so that nothing written into the new folder can change the old version);
        the body may overwrite them.
    """
    target = Path(target)
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise MissingFile(target, f"cannot be created: folder {str(parent)!r} does not exist", "create the parent folder first")
    remove_stale(target)
    if os.path.lexists(target) and (target.is_symlink() or not target.is_dir()):
        raise BadFile(target, "exists and is not a folder", "remove it or choose another output folder")
    tmp = parent / temp_name(target.name)
    try:
        tmp.mkdir()
    except OSError as e:
        raise BadFile(target, f"cannot be written: {e.strerror or type(e).__name__} in {str(parent)!r}", "choose a writable folder") from None
    try:
        if carry is not None and target.is_dir():
            for entry in os.scandir(target):
                if entry.is_file(follow_symlinks=False) and not entry.name.startswith(f".{target.name}.") and carry(entry.name):
                    shutil.copy2(entry.path, tmp / entry.name)
        yield tmp
        swap_in(tmp, target)
    except BaseException:
        _remove(tmp)
        raise
