"""Atomic output: write to a temporary file in the target's folder, then rename over it.

The temporary file is ``.<stem>.<pid>.<random>.tmp<ext>`` beside the target, so a reader never
sees a half-written file and a failed or interrupted run leaves nothing that looks finished.
A run killed outright (SIGKILL) cannot clean up; the next write to the same target removes
the temporary files of writers that are no longer alive. The finished file gets the
permissions the umask gives (as ``open`` would), not mkstemp's 0600.
"""

from __future__ import annotations

import contextlib
import glob
import os
import re
import tempfile
from collections.abc import Iterator

from stitchmesh import interrupt


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale(path: str) -> list[str]:
    """Remove the temporary files of dead writers of ``path``; returns what was removed."""
    folder = os.path.dirname(os.path.abspath(path))
    stem, ext = os.path.splitext(os.path.basename(path))
    pattern = re.compile(rf"\.{re.escape(stem)}\.(\d+)\.[^.]+\.tmp{re.escape(ext)}$")
    removed = []
    for candidate in glob.glob(os.path.join(glob.escape(folder), f".{glob.escape(stem)}.*.tmp*")):
        m = pattern.search(os.path.basename(candidate))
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
    interruption remove it."""
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    remove_stale(path)
    stem, ext = os.path.splitext(os.path.basename(path))
    fd, tmp = tempfile.mkstemp(prefix=f".{stem}.{os.getpid()}.", suffix=f".tmp{ext}", dir=folder)
    os.close(fd)
    try:
        yield tmp
        interrupt.check()                      # an interrupted run renames nothing into place
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise
