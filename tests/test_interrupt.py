"""Interrupted runs: real signals sent to a real stage run stop it between steps with 130 or
143 and a message, leaving no output (only the partial history of the steps it made); an
interrupted write renames nothing into place; temporary files of killed writers are removed by
the next write; outputs honour the umask."""

from __future__ import annotations

import os
import signal
import subprocess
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


@pytest.fixture(scope="module")
def stitches(tmp_path_factory):
    return label_and_tessellate(tmp_path_factory.mktemp("interrupt"), CONFIG)[2]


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
    deadline = time.monotonic() + 120
    while not partial.exists() and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(1.0)                                  # well inside the steps
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=120)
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


def test_a_signal_while_the_stage_starts_up_stops_it_cleanly(stitches, tmp_path):
    for delay in (0.3, 0.8):               # after Python starts, while the stage imports
        proc = subprocess.Popen([tool("stitchmesh-mesh-relax"), str(stitches), "-o",
                                 str(tmp_path / "r.h5")], stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        time.sleep(delay)                            # still importing its modules
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 130 and "Traceback" not in err, err
        assert not (tmp_path / "r.h5").exists()


@pytest.mark.parametrize("delay", [0.3, 0.8, 1.3])
def test_a_signal_during_yarn_gen_leaves_no_output(stitches, tmp_path, delay):
    """SIGTERM while yarn-gen starts, builds its stitch models or writes: it exits 143 with a
    message and leaves no yarn file, no BCC and no OBJ (or, if it finished first, all of them)."""
    out = tmp_path / "y.h5"
    proc = subprocess.Popen([tool("stitchmesh-yarn-gen"), str(stitches), "-o", str(out),
                             "--set", "bcc=true", "--set", "obj=true"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(delay)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert "Traceback" not in err, err
    written = [p.exists() for p in (out, tmp_path / "y.bcc", tmp_path / "y.obj")]
    if proc.returncode == 0:
        assert all(written)
    else:
        assert proc.returncode == 143 and not any(written), err
        assert not [p for p in os.listdir(tmp_path) if p.startswith(".")]   # no temporary files
