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
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stitchmesh.errors import SchemaError
from stitchmesh.formats.history import HistoryWriter, check_partial, partial_path, read_history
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


def _thirty(tmp_path) -> str:
    """A partial history of 30 records (an interrupted run's)."""
    path = str(tmp_path / "h.nc")
    w = HistoryWriter(path, VARIABLES, {"title": "t"})
    for k in range(1, 31):
        w.append({"step": k, "residual": 1.0 / k, "energy": 2.0 * k})
    w.close()
    return partial_path(path)


def _damaged(partial: str, data: bytes) -> str:
    with open(partial, "wb") as fh:
        fh.write(data)
    return partial


def test_a_whole_partial_history_passes_the_check(tmp_path):
    partial = _thirty(tmp_path)
    assert check_partial(partial, VARIABLES, 30, counter="step") == 30
    assert check_partial(partial, VARIABLES, 12, counter="step") == 30


def _corruptions(partial: str) -> dict:
    """name -> bytes of a damaged copy of the 30-record partial history."""
    import h5py

    raw = open(partial, "rb").read()
    out = {f"truncated to {n} of {len(raw)} bytes": raw[:n]
           for n in sorted({0, 1, 3, 4, 8, 32, 100, len(raw) // 4, len(raw) // 2,
                            len(raw) - 240, len(raw) - 8, len(raw) - 1})}
    for offset in (0, 3, 4, 12, 40, 200):
        garbled = bytearray(raw)
        garbled[offset:offset + 8] = b"\xff\x13\x00\x7f\xee\x01\x80\x42"
        out[f"garbled at byte {offset}"] = bytes(garbled)
    out["empty"] = b""
    out["text"] = b"an older run's history\n"
    other = partial + ".h5"
    with h5py.File(other, "w") as fh:
        fh["step"] = np.arange(30)
    out["an HDF5 file"] = open(other, "rb").read()
    os.remove(other)
    return out


@pytest.mark.parametrize("case", ["truncated", "garbled", "empty", "text", "an HDF5 file"])
def test_a_damaged_partial_history_is_refused_whole(tmp_path, case):
    """A truncated or garbled partial history (netCDF-C opens some of them and reads the
    records a truncated one lacks as zeros) is refused by check_partial and by a resuming
    writer, with a SchemaError naming the file, never an OSError from netCDF."""
    partial = _thirty(tmp_path)
    cases = {k: v for k, v in _corruptions(partial).items() if k.startswith(case)}
    assert cases
    for name, data in cases.items():
        _damaged(partial, data)
        with pytest.raises(SchemaError) as err:
            check_partial(partial, VARIABLES, 30, counter="step")
        assert str(err.value).startswith(partial + ": "), (name, str(err.value))
        with pytest.raises(SchemaError, match="netCDF classic|no variable"):
            HistoryWriter(str(tmp_path / "h.nc"), VARIABLES, resume=True)


def test_a_partial_history_that_does_not_hold_the_records_is_refused(tmp_path):
    import netCDF4

    partial = _thirty(tmp_path)
    with pytest.raises(SchemaError, match="holds 30 records; the checkpoint counts 31"):
        check_partial(partial, VARIABLES, 31, counter="step")
    with netCDF4.Dataset(partial, "a") as ds:             # records out of order
        ds.variables["step"][7] = 30
    with pytest.raises(SchemaError, match="record 8 has step 30, not 8"):
        check_partial(partial, VARIABLES, 10, counter="step")
    assert check_partial(partial, VARIABLES, 7, counter="step") == 30
    os.remove(partial)
    with pytest.raises(SchemaError, match="there is no history to continue"):
        check_partial(partial, VARIABLES, 1)
    w = HistoryWriter(str(tmp_path / "h.nc"), {"step": VARIABLES["step"],
                                              "residual": HistoryVariable("N", "r", "i4")})
    w.close()
    with pytest.raises(SchemaError, match="'residual' is not one f8 value"):
        check_partial(partial, {"step": VARIABLES["step"], "residual": VARIABLES["residual"]})


@given(st.integers(min_value=0, max_value=10_000))
@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_every_truncation_of_a_partial_history_is_refused(tmp_path, cut):
    """Property: a partial history cut anywhere short of its end is refused whole."""
    partial = partial_path(str(tmp_path / "h.nc"))
    if not os.path.exists(partial + ".whole"):
        os.replace(_thirty(tmp_path), partial + ".whole")
    raw = open(partial + ".whole", "rb").read()
    _damaged(partial, raw[:cut % len(raw)])
    with pytest.raises(SchemaError):
        check_partial(partial, VARIABLES, 1)


def test_a_full_disk_ends_the_writer_with_no_partial_file(tmp_path, monkeypatch):
    """On a 64 KiB file system the writer's flush fails: "no space left on device: <partial
    file>" (exit 2), the file removed; the netCDF handle is closed once (a second close after
    the failed one crashed the interpreter). A disk already full refuses the new file alike."""
    import gc

    from full_disk import full_disk
    from stitchmesh.errors import StitchMeshError

    folder = str(tmp_path / "small")
    with full_disk(folder, 64 * 1024, monkeypatch):
        path = os.path.join(folder, "run-history.nc")
        w = HistoryWriter(path, VARIABLES)
        with pytest.raises(StitchMeshError) as err:
            for k in range(1, 10_000):
                w.append({"step": k, "residual": 1.0, "energy": 1.0})
        assert str(err.value) == f"no space left on device: {partial_path(path)}"
        assert err.value.exit_code == 2 and os.listdir(folder) == []
        w.close()
        del w
        gc.collect()
        with open(os.path.join(folder, "filler"), "wb") as fh:
            fh.write(b"x" * (64 * 1024 - 4096))
        with pytest.raises(StitchMeshError) as err:
            HistoryWriter(path, VARIABLES, {"title": "x" * 8192})
        assert str(err.value) == f"no space left on device: {partial_path(path)}"
        assert os.listdir(folder) == ["filler"]
