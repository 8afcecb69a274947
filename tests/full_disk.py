"""A folder on a small file system, for the tests of writers that find their disk full.

Where the tests run as root and may mount, the folder is a tmpfs of the size asked for, so the
writers meet a real ENOSPC from the kernel. Elsewhere the full disk is injected at the writes:
os.write to a file in the folder raises ENOSPC once ``size`` bytes have gone into the folder's
files, and a netCDF flush (Dataset.sync) of a file there raises netCDF's "No space left on
device" at once.
"""

from __future__ import annotations

import contextlib
import errno
import os
import subprocess
from collections.abc import Iterator


def _mount(folder: str, size: int) -> bool:
    if os.geteuid() != 0:
        return False
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", folder],
                         capture_output=True, text=True)
    return res.returncode == 0


@contextlib.contextmanager
def full_disk(folder: str, size: int, monkeypatch) -> Iterator[str]:
    """Yield ``folder`` (created) on a file system of ``size`` bytes (a multiple of 4096)."""
    os.makedirs(folder, exist_ok=True)
    if _mount(folder, size):
        try:
            yield "tmpfs"
        finally:
            subprocess.run(["umount", "-l", folder], check=True)
        return
    _inject(folder, size, monkeypatch)
    yield "injected"


def _inject(folder: str, size: int, monkeypatch) -> None:
    import netCDF4

    root = os.path.realpath(folder) + os.sep
    written = [0]

    def inside(fd: int) -> bool:
        with contextlib.suppress(OSError):
            return os.readlink(f"/proc/self/fd/{fd}").startswith(root)
        return False

    real_write = os.write

    def write(fd, data):
        if inside(fd):
            written[0] += len(data)
            if written[0] > size:
                raise OSError(errno.ENOSPC, "No space left on device")
        return real_write(fd, data)

    class FullDataset(netCDF4.Dataset):
        def sync(self):
            if self.filepath().startswith(root):
                raise RuntimeError("No space left on device")
            super().sync()

    monkeypatch.setattr(os, "write", write)
    monkeypatch.setattr(netCDF4, "Dataset", FullDataset)
