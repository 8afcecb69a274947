"""The general history writer: any stage's declared variables, appended record by record and
flushed, kept when the writer is killed, continued by a resumed run, committed to its final name
only at the end."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from stitchmesh.errors import SchemaError
from stitchmesh.formats.history import HistoryWriter, partial_path, read_history
from stitchmesh.stagespec import HistoryVariable

VARIABLES = {"step": HistoryVariable("1", "step number", "i4"),
             "residual": HistoryVariable("N", "force residual"),
             "energy": HistoryVariable("J", "energy")}


def test_records_append_and_commit_with_units(tmp_path):
    path = str(tmp_path / "run-history.nc")
    w = HistoryWriter(path, VARIABLES, {"title": "a run", "converged": False})
    for k in range(1, 6):
        w.append({"step": k, "residual": 1.0 / k, "energy": 10.0 - k})
    assert len(w) == 5 and not os.path.exists(path) and os.path.exists(partial_path(path))
    w.commit({"converged": True, "stop_reason": "done"})
    assert os.path.exists(path) and not os.path.exists(partial_path(path))
    data, attrs = read_history(path)
    assert data["step"].dtype == np.int32 and (data["step"] == np.arange(1, 6)).all()
    assert np.allclose(data["residual"], 1.0 / np.arange(1, 6))
    assert attrs["converged"] == 1 and attrs["stop_reason"] == "done" and attrs["title"] == "a run"
    import netCDF4

    with netCDF4.Dataset(path) as ds:
        assert ds.variables["energy"].units == "J" and ds.Conventions == "CF-1.8"
        assert ds.dimensions["iteration"].isunlimited()


def test_a_resumed_run_continues_the_history(tmp_path):
    path = str(tmp_path / "h.nc")
    w = HistoryWriter(path, VARIABLES)
    for k in range(1, 4):
        w.append({"step": k, "residual": 0.5 ** k, "energy": 1.0})
    w.close()                                       # interrupted: the partial file stays
    r = HistoryWriter(path, VARIABLES, resume=True)
    assert len(r) == 3 and r.last()["step"] == 3
    for k in range(4, 6):
        r.append({"step": k, "residual": 0.5 ** k, "energy": 1.0})
    r.commit()
    data, _ = read_history(path)
    assert (data["step"] == np.arange(1, 6)).all()
    w = HistoryWriter(path, {"other": HistoryVariable("1", "x")})
    w.close()
    with pytest.raises(SchemaError, match="no variable 'energy'"):
        HistoryWriter(path, VARIABLES, resume=True)


def test_undeclared_variable_is_refused(tmp_path):
    w = HistoryWriter(str(tmp_path / "h.nc"), VARIABLES)
    with pytest.raises(KeyError):
        w.append({"stpe": 1})
    w.discard()
    assert not os.listdir(tmp_path)


WRITER = """
import sys, time
from stitchmesh.formats.history import HistoryWriter
from stitchmesh.stagespec import HistoryVariable
w = HistoryWriter(sys.argv[1], {"step": HistoryVariable("1", "step", "i4")})
k = 0
while True:
    k += 1
    w.append({"step": k})
    if k == 20:
        print("ready", flush=True)
    time.sleep(0.002)
"""


def test_a_killed_writer_leaves_every_flushed_record(tmp_path):
    path = str(tmp_path / "h.nc")
    proc = subprocess.Popen([sys.executable, "-c", WRITER, path], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(0.2)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    data, _ = read_history(partial_path(path))
    steps = data["step"]
    assert len(steps) >= 20 and (steps == np.arange(1, len(steps) + 1)).all()


def test_truncate_keeps_the_first_records_for_a_resumed_run(tmp_path):
    from stitchmesh.formats.history import HistoryWriter, read_history
    from stitchmesh.stagespec import HistoryVariable

    variables = {"step": HistoryVariable("1", "step", "i4"), "x": HistoryVariable("m", "x")}
    path = str(tmp_path / "h.nc")
    w = HistoryWriter(path, variables, {"title": "t"})
    for k in range(5):
        w.append({"step": k + 1, "x": 0.5 * k})
    w.close()
    w = HistoryWriter(path, variables, resume=True)
    w.truncate(3)
    w.append({"step": 4, "x": 9.0})
    w.commit()
    data, attrs = read_history(path)
    assert list(data["step"]) == [1, 2, 3, 4] and list(data["x"]) == [0.0, 0.5, 1.0, 9.0]
    assert attrs["title"] == "t" and data["x"].dtype.kind == "f"
