"""Atomic output: write to a temporary file in the target's folder, then rename over it.

The temporary file is ``.<stem>.<pid>.<random>.tmp<ext>`` beside the target, so a reader never
sees a half-written file and a failed or interrupted run leaves nothing that looks finished.
A run killed outright (SIGKILL, a crash) cannot clean up; the next write to the same target,
or to one of its family (``<stem>.<ext>``, ``<stem>-<suffix>.<ext>``: the views and side outputs
of one stage file), removes the temporary files of writers that are no longer alive. The
finished file gets the permissions the umask gives (as ``open`` would), not mkstemp's 0600.

A full disk (ENOSPC, or EDQUOT) anywhere inside :func:`atomic_path` becomes
:class:`DiskFullError`: one line ``no space left on device: <file>``, exit 2, the temporary
file removed. Writers build their bytes in memory (HDF5 through the core driver, VTK XML as a
string, PNG into a buffer) and hand them to :func:`write_bytes`, which writes them with plain
``os.write`` calls, so a full disk arrives as a clean ``OSError`` and never inside a C library
that cannot unwind from it (h5py's cleanup crashed with a segmentation fault on a full disk).
"""

from __future__ import annotations

import contextlib
import errno
import glob
import os
import re
import tempfile
from collections.abc import Iterator

from stitchmesh import interrupt
from stitchmesh.errors import StitchMeshError

DISK_FULL_ERRNOS = (errno.ENOSPC, errno.EDQUOT)
_FULL_TEXT = ("no space left on device", "errno = 28", "disk quota exceeded")
CHUNK = 1 << 20


class DiskFullError(StitchMeshError):
    """The file system of an output is full: ``no space left on device: <file>`` (exit 2);
    nothing of the output is left behind."""

    def __init__(self, path: str, quota: bool = False) -> None:
        super().__init__("disk quota exceeded" if quota else "no space left on device", path=path)

    def __str__(self) -> str:
        return f"{self.message}: {self.path}"


def is_disk_full(exc: BaseException) -> bool:
    """Whether ``exc`` says the disk (or the quota) is full: errno ENOSPC or EDQUOT, or an HDF5
    or VTK error whose text carries that errno."""
    if not isinstance(exc, OSError):
        return False
    if exc.errno in DISK_FULL_ERRNOS:
        return True
    text = str(exc).lower()
    return any(t in text for t in _FULL_TEXT)


def disk_full_error(exc: OSError, path: str) -> DiskFullError:
    """The DiskFullError for ``exc`` raised while writing ``path``."""
    return DiskFullError(path, quota=exc.errno == errno.EDQUOT or "quota" in str(exc).lower())


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def stale_pattern(stem: str) -> re.Pattern:
    """The temporary names of writers of ``<stem>.*`` and ``<stem>-*.*`` (group 1: the pid):
    ``.<name>.<pid>.<random>.tmp<ext>``, with any chain of extensions after ``.tmp``."""
    return re.compile(rf"\.{re.escape(stem)}(?:[.-][^/]*)?\.(\d+)\.[^./]+\.tmp(?:\.[^./]+)*$")


def remove_stale(path: str) -> list[str]:
    """Remove the temporary files of dead writers of ``path`` and of its family (the same stem
    with another extension or a ``-suffix``); returns what was removed."""
    folder = os.path.dirname(os.path.abspath(path))
    stem = os.path.splitext(os.path.basename(path))[0]
    pattern = stale_pattern(stem)
    removed = []
    for candidate in sorted(glob.glob(os.path.join(glob.escape(folder),
                                                   f".{glob.escape(stem)}*.tmp*"))):
        m = pattern.fullmatch(os.path.basename(candidate))
        if m and not _alive(int(m.group(1))):
            with contextlib.suppress(FileNotFoundError):
                os.remove(candidate)
                removed.append(candidate)
    return removed


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str) -> Iterator[str]:
    """Yield a temporary path beside ``path``; on success rename it to ``path``, on error or
    interruption remove it. A full disk inside becomes DiskFullError naming ``path``."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    remove_stale(path)
    stem, ext = os.path.splitext(os.path.basename(path))
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{stem}.{os.getpid()}.", suffix=f".tmp{ext}",
                                   dir=folder)
    except OSError as exc:
        if is_disk_full(exc):
            raise disk_full_error(exc, path) from None
        raise
    os.close(fd)
    try:
        yield tmp
        interrupt.check()                      # an interrupted run renames nothing into place
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        if is_disk_full(exc):
            raise disk_full_error(exc, path) from None
        raise


def write_all(fd: int, data) -> None:
    """Write every byte of ``data`` (bytes-like) to the open descriptor ``fd``."""
    view = memoryview(data).cast("B")
    while len(view):
        n = os.write(fd, view[:CHUNK])
        view = view[n:]


def write_bytes(path: str, data) -> None:
    """Write ``data`` (bytes-like) to ``path`` atomically with plain os writes (a full disk:
    DiskFullError, nothing left behind)."""
    with atomic_path(path) as tmp:
        fd = os.open(tmp, os.O_WRONLY | os.O_TRUNC)
        try:
            write_all(fd, data)
        finally:
            os.close(fd)


def write_text(path: str, text: str) -> None:
    """Write ``text`` as UTF-8 to ``path`` atomically (see write_bytes)."""
    write_bytes(path, text.encode("utf-8"))


def remove_files(*paths: str) -> None:
    """Remove each of ``paths`` that exists (a path never made is fine)."""
    for path in paths:
        with contextlib.suppress(FileNotFoundError):
            os.remove(path)


@contextlib.contextmanager
def removed_on_failure(*paths: str, on: tuple[type[BaseException], ...] = (BaseException,),
                       unless: tuple[type[BaseException], ...] = ()) -> Iterator[None]:
    """Remove ``paths`` (those that exist) when the block raises an exception of the types
    ``on`` (default: any, KeyboardInterrupt and interrupt.Interrupted included) that is none of
    ``unless``, then raise it again; on success, or any other exception, keep them. What a
    stage command wraps its run in, so that a failed run leaves no output behind, not even an
    older one."""
    try:
        yield
    except BaseException as exc:
        if isinstance(exc, on) and not isinstance(exc, unless):
            remove_files(*paths)
        raise
