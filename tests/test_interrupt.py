"""Interrupted runs: real signals sent to a real stage run stop it between steps with 130 or
143 and a message, leaving no output (only the partial history of the steps it made); an
interrupted write renames nothing into place; temporary files of killed writers are removed by
the next write; outputs honour the umask."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from conftest import label_and_tessellate, tool
from stitchmesh import interrupt
from stitchmesh.formats.atomic import atomic_path, remove_stale
from stitchmesh.formats.history import read_history

CONFIG = """
[scenes.s]
input = { generator = "tube", radius = 0.5, height = 1.0, segments = 16, rings = 6 }
stitch_size = 0.04
stages = ["label", "tessellate", "mesh-relax"]
"""


POLL = 0.02          # seconds between looks for an event (never a wait for a phase)
SAFETY = 900         # seconds after which a run that never shows the event fails the test


@pytest.fixture(scope="module")
def stitches(tmp_path_factory):
    return label_and_tessellate(tmp_path_factory.mktemp("interrupt"), CONFIG)[2]


def _catches(pid: int, sig: int) -> bool:
    """Whether process ``pid`` has a handler for ``sig`` (SigCgt in /proc/<pid>/status)."""
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("SigCgt:"):
                    return bool(int(line.split()[1], 16) >> (int(sig) - 1) & 1)
    except OSError:
        pass
    return False


def wait_until(proc: subprocess.Popen, event, what: str) -> None:
    """Look for ``event()`` until it holds; fail if the process ends first or SAFETY passes."""
    deadline = time.monotonic() + SAFETY
    while not event():
        if proc.poll() is not None:
            _, err = proc.communicate()
            pytest.fail(f"the run ended (exit {proc.returncode}) before {what}: {err}")
        if time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"no sign of {what} in {SAFETY} s")
        time.sleep(POLL)


def wait_for_handlers(proc: subprocess.Popen) -> None:
    """Until the stage has installed stitchmesh.interrupt's handlers: it then catches SIGTERM,
    which Python alone leaves at its default (and both handlers are installed together)."""
    if not sys.platform.startswith("linux"):
        pytest.skip("reads /proc/<pid>/status (Linux)")
    wait_until(proc, lambda: _catches(proc.pid, signal.SIGTERM), "its signal handlers")


def _records(path) -> int:
    """Records in a history file being written (0 while it is absent or its header is new)."""
    try:
        return len(read_history(str(path))[0]["step"])
    except (OSError, KeyError, RuntimeError, ValueError):
        return 0


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_during_the_solve_stops_the_run_cleanly(stitches, tmp_path, sig, code):
    out = tmp_path / "r.h5"
    out.write_bytes(b"an older run's output")
    (tmp_path / "r-history.nc").write_bytes(b"an older run's history")
    proc = subprocess.Popen([tool("stitchmesh-mesh-relax"), str(stitches), "-o", str(out),
                             "--set", "max_steps=1000000", "--set", "tolerance=1e-14",
                             "--set", "step=0.01"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    partial = tmp_path / "r-history.partial.nc"
    # inside the steps: two of them recorded (the file alone appears during setup)
    wait_until(proc, lambda: _records(partial) >= 2, "two steps in the history")
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=SAFETY)
    assert proc.returncode == code, err
    assert f"interrupted by {signal.Signals(sig).name}" in err
    assert "Traceback" not in err and "SystemError" not in err
    assert not out.exists() and not (tmp_path / "r-history.nc").exists()
    data, _ = read_history(str(partial))
    steps = data["step"]
    assert len(steps) >= 2 and (steps == np.arange(1, len(steps) + 1)).all()
    assert sorted(os.listdir(tmp_path)) == ["r-history.partial.nc"]


def test_an_interrupted_write_renames_nothing_into_place(tmp_path):
    target = tmp_path / "out.h5"
    interrupt.install()
    try:
        with pytest.raises(interrupt.Interrupted) as info:
            with atomic_path(str(target)) as tmp:
                with open(tmp, "w") as fh:
                    fh.write("half")
                os.kill(os.getpid(), signal.SIGTERM)   # arrives while the file is written
                time.sleep(0.05)
        assert info.value.exit_code == 143
    finally:
        interrupt.uninstall()
    assert os.listdir(tmp_path) == []


def test_temporary_files_of_killed_writers_are_removed_by_the_next_write(tmp_path):
    target = tmp_path / "out.h5"
    dead = subprocess.Popen(["true"])
    dead.wait()                                      # a pid that no process has now
    stale = tmp_path / f".out.{dead.pid}.abc123.tmp.h5"
    live = tmp_path / f".out.{os.getpid()}.def456.tmp.h5"
    other = tmp_path / f".other.{dead.pid}.abc123.tmp.h5"
    for p in (stale, live, other):
        p.write_bytes(b"x")
    assert remove_stale(str(target)) == [str(stale)]
    with atomic_path(str(target)) as tmp:
        with open(tmp, "w") as fh:
            fh.write("done")
    assert sorted(os.listdir(tmp_path)) == sorted([live.name, other.name, "out.h5"])


@pytest.mark.parametrize("mask, mode", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_outputs_honour_the_umask(tmp_path, mask, mode):
    old = os.umask(mask)
    try:
        with atomic_path(str(tmp_path / "f.vtu")) as tmp:
            with open(tmp, "w") as fh:
                fh.write("x")
    finally:
        os.umask(old)
    assert os.stat(tmp_path / "f.vtu").st_mode & 0o777 == mode


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_while_the_stage_starts_up_stops_it_cleanly(stitches, tmp_path, sig, code):
    """The signal arrives as soon as the launcher has installed the handlers, before the
    stage's modules are imported (the earliest point the stage answers for)."""
    proc = subprocess.Popen([tool("stitchmesh-mesh-relax"), str(stitches), "-o",
                             str(tmp_path / "r.h5")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    wait_for_handlers(proc)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=SAFETY)
    assert proc.returncode == code and "Traceback" not in err, err
    assert not (tmp_path / "r.h5").exists()


def _writing(folder) -> bool:
    """Whether a temporary file (a write in progress) is in ``folder``."""
    return any(p.startswith(".") for p in os.listdir(folder))


@pytest.mark.parametrize("phase", ["start", "write"])
def test_a_signal_during_yarn_gen_leaves_no_output(stitches, tmp_path, phase):
    """SIGTERM as yarn-gen starts (its handlers just installed) or once its first temporary
    file exists (it writes): it exits 143 with a message and leaves no yarn file, no BCC and no
    OBJ (or, if it finished before the signal came, all of them)."""
    out = tmp_path / "y.h5"
    proc = subprocess.Popen([tool("stitchmesh-yarn-gen"), str(stitches), "-o", str(out),
                             "--set", "bcc=true", "--set", "obj=true"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_handlers(proc)
    if phase == "write":
        while proc.poll() is None and not _writing(tmp_path):
            time.sleep(POLL / 10)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=SAFETY)
    assert "Traceback" not in err, err
    written = [p.exists() for p in (out, tmp_path / "y.bcc", tmp_path / "y.obj")]
    if proc.returncode == 0:
        assert all(written)
    else:
        assert proc.returncode == 143 and not any(written), err
        assert not [p for p in os.listdir(tmp_path) if p.startswith(".")]   # no temporary files
