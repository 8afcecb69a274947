"""Every writer on a full file system (issue 27, item 3): each stage's .h5, export's .vtu/.vtp,
render's PNG, the checks' json, yarn-gen's BCC and OBJ. Each exits 2 with the one line
``no space left on device: <file>`` and leaves no partial or temporary file; a temporary file
that a crashed run left is swept by the next run.

The full disk is a 2 MB tmpfs filled to the last byte where ``mount`` is permitted (root in a
sandbox that allows it); elsewhere ENOSPC is injected at every ``os.write`` into the output
folder (the tools are started through a launcher that patches it), so the suite still runs.
STITCHMESH_TEST_DISK=injected forces the injection where mounting works."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass

import numpy as np
import pytest

from conftest import run_tool, write_obj
from stitchmesh.formats.atomic import DiskFullError, remove_stale
from stitchmesh.numerics import generators
from test_corruption import build_files

LAUNCHER = r"""
import errno, os, sys
from importlib.metadata import entry_points

folder = os.path.realpath(sys.argv[1]) + os.sep
real_write = os.write


def write(fd, data):
    try:
        target = os.path.realpath(os.readlink(f"/proc/self/fd/{fd}"))
    except OSError:
        target = ""
    if target.startswith(folder):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    return real_write(fd, data)


os.write = write
name = sys.argv[2]
(ep,) = [e for e in entry_points(group="console_scripts") if e.name == name]
sys.argv = [name, *sys.argv[3:]]
sys.exit(ep.load()())
"""


@dataclass
class Disk:
    """The output folder and how it is full: ``tmpfs`` (a real full file system) or
    ``injected`` (ENOSPC raised at every os.write into it)."""

    folder: str
    mode: str

    def fill(self) -> None:
        """Use up every free byte (tmpfs); nothing to do where ENOSPC is injected."""
        if self.mode != "tmpfs":
            return
        fd = os.open(os.path.join(self.folder, "filler"), os.O_WRONLY | os.O_CREAT | os.O_APPEND)
        try:
            for size in (1 << 16, 4096, 1):        # big blocks, then the last partial ones
                try:
                    while True:
                        os.write(fd, b"\0" * size)
                except OSError as exc:
                    assert exc.errno == errno.ENOSPC
        finally:
            os.close(fd)

    def empty(self) -> None:
        for entry in os.listdir(self.folder):
            path = os.path.join(self.folder, entry)
            shutil.rmtree(path) if os.path.isdir(path) else os.remove(path)

    def listing(self) -> list[str]:
        return sorted(os.path.relpath(os.path.join(d, f), self.folder)
                      for d, _, files in os.walk(self.folder) for f in files)

    def run(self, tool: str, *args: str) -> subprocess.CompletedProcess:
        if self.mode == "tmpfs":
            return run_tool(tool, *args)
        return subprocess.run([sys.executable, "-c", LAUNCHER, self.folder, tool, *args],
                              capture_output=True, text=True, timeout=300)


def _mount(folder: str) -> bool:
    if os.environ.get("STITCHMESH_TEST_DISK") == "injected" or shutil.which("mount") is None:
        return False
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", folder],
                         capture_output=True, text=True)
    return res.returncode == 0


@pytest.fixture(scope="module")
def disk(tmp_path_factory):
    folder = str(tmp_path_factory.mktemp("full-disk"))
    mounted = _mount(folder)
    yield Disk(folder, "tmpfs" if mounted else "injected")
    if mounted:
        subprocess.run(["umount", folder], check=True)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory) -> dict[str, str]:
    folder = str(tmp_path_factory.mktemp("full-disk-inputs"))
    files = build_files(folder)
    v, o, c = generators.sheet(0.6, 0.5, columns=3, rows=2)
    files["obj"] = write_obj(os.path.join(folder, "sheet.obj"), v, o, c)
    return files


def writers(files: dict[str, str], out: str) -> dict[str, tuple[list[str], str]]:
    """tool -> (arguments, the file it must name) with every output in ``out``."""
    o = lambda name: os.path.join(out, name)   # noqa: E731
    return {
        "stitchmesh-label": ([files["obj"], "-o", o("label.h5")], o("label.h5")),
        "stitchmesh-remesh": ([files["obj"], "-o", o("remesh.h5"), "--stitch-size", "0.1",
                               "0.1"], o("remesh.h5")),
        "stitchmesh-tessellate": ([files["labelled"], "-o", o("tessellate.h5"), "--stitch-size",
                                   "0.05", "0.05"], o("tessellate.h5")),
        "stitchmesh-pattern": ([files["stitch"], "-o", o("pattern.h5")], o("pattern.h5")),
        "stitchmesh-mesh-relax": ([files["stitch"], "-o", o("mesh-relax.h5"), "--set",
                                   "max_steps=2", "--set", "history=false"], o("mesh-relax.h5")),
        "stitchmesh-yarn-gen": ([files["stitch"], "-o", o("yarn-gen.h5"), "--set", "bcc=true",
                                 "--set", "obj=true"], o("yarn-gen.h5")),
        "stitchmesh-yarn-relax": ([files["yarn"], "-o", o("yarn-relax.h5"), "--set",
                                   "max_steps=1", "--set", "history=false"], o("yarn-relax.h5")),
        "stitchmesh-export": ([files["yarn"], "-o", o("yarns")], o("yarns.vtu")),
        "stitchmesh-render": ([files["stitch"], "-o", o("pattern.png"), "--size", "64"],
                              o("pattern.png")),
    }


TOOLS = ("stitchmesh-label", "stitchmesh-remesh", "stitchmesh-tessellate", "stitchmesh-pattern",
         "stitchmesh-mesh-relax", "stitchmesh-yarn-gen", "stitchmesh-yarn-relax",
         "stitchmesh-export", "stitchmesh-render")


def assert_clean_refusal(res: subprocess.CompletedProcess, tool: str, named: str) -> None:
    """Exit 2 and, as the last line, ``<tool>: error: no space left on device: <file>``; no
    traceback, no HDF5 diagnostics, the message once."""
    assert res.returncode == 2, (tool, res.returncode, res.stderr[-3000:])
    assert "Traceback" not in res.stderr and "HDF5-DIAG" not in res.stderr, res.stderr[-3000:]
    assert res.stderr.strip().splitlines()[-1] == f"{tool}: error: no space left on device: {named}"
    assert res.stderr.count("no space left on device") == 1, res.stderr


@pytest.mark.parametrize("tool", TOOLS)
def test_every_writer_on_a_full_disk_exits_2_naming_the_file_and_leaves_nothing(disk, inputs,
                                                                               tool):
    disk.empty()
    args, named = writers(inputs, disk.folder)[tool]
    disk.fill()
    before = disk.listing()
    res = disk.run(tool, *args, "-q")
    assert_clean_refusal(res, tool, named)
    assert disk.listing() == before             # no output, no partial or temporary file
    disk.empty()


def test_the_checks_on_a_full_disk_exit_2_naming_their_json(disk, inputs):
    from stitchmesh.checks.__main__ import check_scene

    disk.empty()
    scene = os.path.join(disk.folder, "scene")
    os.makedirs(scene)
    shutil.copyfile(inputs["yarn"], os.path.join(scene, "yarn-gen.h5"))
    name = "checks.json" if check_scene(scene)["ok"] else "checks-failed.json"
    disk.fill()
    before = disk.listing()
    res = disk.run("stitchmesh-checks", scene)
    assert_clean_refusal(res, "stitchmesh-checks", os.path.join(scene, name))
    assert disk.listing() == before
    disk.empty()


NEARLY_FULL = {
    "stitchmesh-tessellate": ("labelled", ["--stitch-size", "0.05", "0.05"], "tessellate.h5"),
    # its history (a few kB) fits, the stage file does not: the history goes too
    "stitchmesh-mesh-relax": ("stitch", ["--set", "max_steps=3"], "mesh-relax.h5"),
}


@pytest.mark.parametrize("tool", sorted(NEARLY_FULL))
def test_a_stage_on_a_nearly_full_disk_fails_partway_cleanly(disk, inputs, tool):
    """The issue's case: the output begins to be written, then the disk fills (HDF5 once
    printed 53 'Can't decrement id ref count' blocks and crashed here, in tessellate)."""
    if disk.mode != "tmpfs":
        pytest.skip("needs a real file system with room for part of the file (tmpfs mount)")
    disk.empty()
    disk.fill()
    filler = os.path.join(disk.folder, "filler")
    os.truncate(filler, os.path.getsize(filler) - 16384)
    before = disk.listing()
    source, args, name = NEARLY_FULL[tool]
    out = os.path.join(disk.folder, name)
    res = disk.run(tool, inputs[source], "-o", out, *args, "-q")
    assert_clean_refusal(res, tool, out)
    assert disk.listing() == before
    disk.empty()


def _dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def test_a_temporary_file_a_crashed_export_left_is_swept_by_the_next_run(disk, inputs):
    """A crashed export left ``.<name>.<pid>.<random>.tmp.vtp``, filling the disk; the next
    export's first view (.vtu) sweeps it and the run completes."""
    disk.empty()
    stale = os.path.join(disk.folder, f".yarns.{_dead_pid()}.k3x9_abc.tmp.vtp")
    with open(stale, "wb") as fh:
        fh.write(b"\0" * 400_000)                # more than the views need
    disk.fill()
    if disk.mode == "injected":
        res = run_tool("stitchmesh-export", inputs["yarn"], "-o", os.path.join(disk.folder, "yarns"))
    else:
        res = disk.run("stitchmesh-export", inputs["yarn"], "-o", os.path.join(disk.folder, "yarns"))
    assert res.returncode == 0, res.stderr
    assert not os.path.exists(stale)
    assert [n for n in disk.listing() if n.startswith(".")] == []
    assert {"yarns.vtu", "yarns-edges.vtu", "yarns-input.vtu", "yarns.vtp"} <= set(disk.listing())
    disk.empty()


@pytest.mark.parametrize("target", ["a.h5", "a-edges.vtu", "a.vtp", "pic.png", "x.y.json",
                                    "noext", "yarn-gen.bcc", "run-checkpoint.h5"])
def test_every_temporary_name_atomic_path_makes_is_swept_once_its_writer_is_dead(tmp_path,
                                                                                 target):
    """remove_stale's pattern against every name atomic_path makes (mkstemp's, with the writer's
    pid replaced by a dead one), the old render's ``.tmp.png.png`` and a sibling view's."""
    import tempfile

    stem, ext = os.path.splitext(target)
    dead = _dead_pid()
    fd, made = tempfile.mkstemp(prefix=f".{stem}.{dead}.", suffix=f".tmp{ext}", dir=tmp_path)
    os.close(fd)
    names = [made, str(tmp_path / f".{stem}.{dead}.ab_12xyz.tmp{ext}.png"),
             str(tmp_path / f".{stem}-edges.{dead}.ab_12xyz.tmp.vtu")]
    keep = [str(tmp_path / f".{stem}.{os.getpid()}.ab_12xyz.tmp{ext}"),    # a live writer
            str(tmp_path / f".other{stem}.{dead}.ab_12xyz.tmp{ext}"),     # another target
            str(tmp_path / f"{stem}.{dead}.ab_12xyz.tmp{ext}")]           # not hidden: not ours
    for p in names + keep:
        open(p, "wb").close()
    assert sorted(remove_stale(str(tmp_path / target))) == sorted(names)
    assert sorted(os.listdir(tmp_path)) == sorted(os.path.basename(p) for p in keep)


@pytest.fixture
def full(disk, monkeypatch):
    """The disk, full; in-process writes into it fail with ENOSPC in either mode."""
    disk.empty()
    disk.fill()
    if disk.mode == "injected":
        real = os.write
        folder = os.path.realpath(disk.folder) + os.sep

        def write(fd, data):
            if os.path.realpath(os.readlink(f"/proc/self/fd/{fd}")).startswith(folder):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return real(fd, data)

        monkeypatch.setattr(os, "write", write)
    yield disk
    monkeypatch.undo()
    disk.empty()


def test_each_file_writer_raises_the_one_line_error_and_leaves_nothing(full, inputs):
    """The writers below the tools: stage files, VTK views, BCC, OBJ lines, text, the contact
    sheet's PNG."""
    from stitchmesh.contact_sheet import write_png
    from stitchmesh.formats import read_stage_file, write_stage_file
    from stitchmesh.formats.atomic import write_text
    from stitchmesh.formats.bcc import curves_from_yarns, write_bcc
    from stitchmesh.formats.vtk import faces_grid, write_obj_lines, write_vtp, write_vtu, \
        yarns_polydata

    sf = read_stage_file(inputs["yarn"])
    before = full.listing()
    out = lambda name: os.path.join(full.folder, name)   # noqa: E731
    for path, write in (
            (out("y.h5"), lambda p: write_stage_file(p, sf)),
            (out("y.vtu"), lambda p: write_vtu(p, faces_grid(sf.mesh))),
            (out("y.vtp"), lambda p: write_vtp(p, yarns_polydata(sf.yarns))),
            (out("y.bcc"), lambda p: write_bcc(p, curves_from_yarns(sf.yarns))),
            (out("y.obj"), lambda p: write_obj_lines(p, sf.yarns)),
            (out("y.json"), lambda p: write_text(p, "{}" * 10000)),
            (out("sheet.png"), lambda p: write_png(np.full((300, 400, 3), 128, np.uint8), p))):
        with pytest.raises(DiskFullError) as info:
            write(path)
        assert str(info.value) == f"no space left on device: {path}"
        assert info.value.exit_code == 2
        assert full.listing() == before, path


def test_an_hdf5_file_made_in_memory_has_the_bytes_h5py_writes_on_disk(tmp_path):
    """The stage files keep their layout (HDF5 1.8-compatible, what ParaView 5.11 reads): the
    in-memory image is byte for byte the file h5py writes itself."""
    import h5py

    from stitchmesh.formats.hdf5 import write_hdf5

    def fill(fh):
        fh.attrs["schema"] = "stitchmesh"
        g = fh.create_group("mesh")
        g.create_dataset("v", data=np.arange(20000.0), compression="gzip", compression_opts=4,
                         shuffle=True)
        g.create_dataset("names", data=np.array(["k", "p"], dtype=object),
                         dtype=h5py.string_dtype("utf-8"))

    with h5py.File(tmp_path / "direct.h5", "w", libver=("earliest", "v110")) as fh:
        fill(fh)
    write_hdf5(str(tmp_path / "memory.h5"), fill)
    assert (tmp_path / "memory.h5").read_bytes() == (tmp_path / "direct.h5").read_bytes()


def test_a_failed_stage_on_a_full_disk_keeps_its_own_error(full):
    """A stage that fails marks the faces at fault in <output>-error.vtu; on a full disk the
    view cannot be written, and the note says so instead of replacing the stage's error."""
    from stitchmesh import cli
    from stitchmesh.formats.vtk import marked_faces_grid

    v, o, c = generators.sheet(0.6, 0.5, columns=3, rows=2)
    path = os.path.join(full.folder, "label-error.vtu")
    before = full.listing()
    note = cli.mark_faces(path, marked_faces_grid(v, o, c, [0, 1]))
    assert note == f"the faces could not be marked in a view (no space left on device: {path})"
    assert full.listing() == before
