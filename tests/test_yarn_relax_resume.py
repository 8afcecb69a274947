"""yarn-relax checkpoints, partial histories and resuming (issue 27).

A run that SIGINT stops at step 10 of 30 leaves its checkpoint and partial history (and
nothing else); resumed, it ends where an uninterrupted run does. Every attribute and dataset of
the checkpoint is checked before use, and the partial history must hold the checkpoint's
records: --resume refuses a bad one (exit 2, naming the file and the element), --auto-resume
(what make passes) says why and starts afresh, ending with a complete history. A run refused
for divergence removes its checkpoint and partial history; a full disk at the checkpoint or the
history is "no space left on device: <file>" with nothing left; a checkpoint writer killed
outright leaves a temporary file with the swept name, which the next run removes. --help and
the module docstrings name the declared solver and stopping defaults.

The runs are made in this process (stitchmesh.stages.yarn_relax.cli.main): an exception that
escaped would be the traceback the command prints, and fails the test.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import os
import re
import shutil
import signal
import subprocess
import sys

import h5py
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import swatch_yarns
from full_disk import full_disk
from stitchmesh import interrupt
from stitchmesh.errors import SchemaError
from stitchmesh.formats.hdf5 import read_stage_file
from stitchmesh.formats.history import HistoryWriter, partial_path, read_history
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.yarn_relax import checkpoint, kernel
from stitchmesh.stages.yarn_relax import cli as yr
from stitchmesh.stages.yarn_relax.spec import STAGE

SETTINGS = {"max_steps": 30, "checkpoint_every": 5, "tolerance": 1e-9}
STOP_AT = 10                        # the step the signal arrives at
CK, PARTIAL = "r-checkpoint.h5", "r-history.partial.nc"
DONE = ["r-history.nc", "r.h5"]


def sets(**extra) -> list[str]:
    return [a for k, v in {**SETTINGS, **extra}.items() for a in ("--set", f"{k}={v}")]


def relax_cli(*argv) -> tuple[int, str]:
    """Run stitchmesh-yarn-relax here: (exit code, stderr); the signal handlers restored."""
    saved = {s: signal.getsignal(s) for s in interrupt.SIGNALS}
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            code = yr.main([str(a) for a in argv])
    finally:
        interrupt.uninstall()
        for s, handler in saved.items():
            signal.signal(s, handler)
    return code, err.getvalue()


@pytest.fixture(scope="module")
def source(tmp_path_factory) -> str:
    """A small stockinette sheet made into yarn (560 control points)."""
    return swatch_yarns(tmp_path_factory.mktemp("yarns"))[1]


@pytest.fixture(scope="module")
def whole(source, tmp_path_factory) -> np.ndarray:
    """The relaxed positions of an uninterrupted run."""
    folder = tmp_path_factory.mktemp("whole")
    code, err = relax_cli(source, "-o", folder / "r.h5", *sets())
    assert code == 0, err
    return read_stage_file(str(folder / "r.h5")).yarns.point_position


@pytest.fixture(scope="module")
def interrupted(source, tmp_path_factory) -> str:
    """The folder of a run that a real SIGINT, sent once step 10's record is written, stopped:
    it keeps exactly its checkpoint and partial history (item 7: an interrupted run keeps
    them)."""
    folder = tmp_path_factory.mktemp("interrupted")
    append = HistoryWriter.append

    def append_then_signal(self, record):
        append(self, record)
        if record["step"] == STOP_AT:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(HistoryWriter, "append", append_then_signal)
        code, err = relax_cli(source, "-o", folder / "r.h5", *sets())
    assert code == 130 and "--resume" in err, err
    assert sorted(os.listdir(folder)) == [CK, PARTIAL]
    return str(folder)


def copy_of(interrupted: str, folder) -> str:
    for name in os.listdir(interrupted):
        shutil.copy(os.path.join(interrupted, name), os.path.join(folder, name))
    return str(folder)


def assert_whole_history(folder: str) -> None:
    data, _ = read_history(os.path.join(folder, "r-history.nc"))
    assert list(data["step"]) == list(range(1, SETTINGS["max_steps"] + 1))


def test_a_resumed_run_ends_where_an_uninterrupted_one_does(source, whole, interrupted,
                                                            tmp_path):
    folder = copy_of(interrupted, tmp_path)
    code, err = relax_cli(source, "-o", tmp_path / "r.h5", *sets(), "--auto-resume")
    assert code == 0, err
    assert f"resuming at step {STOP_AT}" in err
    assert sorted(os.listdir(folder)) == DONE
    assert np.array_equal(read_stage_file(str(tmp_path / "r.h5")).yarns.point_position, whole)
    assert_whole_history(folder)


# ---- the checkpoint's corruption suite (item 6) ------------------------------------------

def _set(name, value):
    def edit(fh):
        fh.attrs[name] = value
    return edit


def _drop(name):
    def edit(fh):
        if name in fh.attrs:
            del fh.attrs[name]
        else:
            del fh[name]
    return edit


def _dataset(name, change):
    def edit(fh):
        data = fh[name][()]
        del fh[name]
        fh[name] = change(data)
    return edit


def _far_point(X):
    out = X.copy()
    out[7, 1] += 0.25 * STOP_AT + 1.0          # beyond 10 steps of at most tau = 0.25
    return out


def _lbfgs_pairs(count):
    def edit(fh):
        s, y = fh["lbfgs/s"][()], fh["lbfgs/y"][()]
        reps = -(-count // len(s))
        for key, value in (("s", s), ("y", y)):
            del fh[f"lbfgs/{key}"]
            fh[f"lbfgs/{key}"] = np.concatenate([value] * reps)[:count]
    return edit


# name -> (edit of the checkpoint file, the element the refusal names, a phrase of it)
CHECKPOINT_CASES = {
    "step 1e12": (_set("step", 1e12), "attribute step", "not a whole number"),
    "step 10**12": (_set("step", np.int64(10 ** 12)), "attribute step", "max_steps = 30"),
    "step [1, 2]": (_set("step", np.array([1, 2])), "attribute step", "not a whole number"),
    "step -5": (_set("step", np.int64(-5)), "attribute step", "0 to max_steps"),
    "step 3.7": (_set("step", 3.7), "attribute step", "not a whole number"),
    "step 29": (_set("step", np.int64(29)), "attribute records", "at step 29"),
    "step 31": (_set("step", np.int64(31)), "attribute step", "max_steps = 30"),
    "step text": (_set("step", "ten"), "attribute step", "not a whole number"),
    "step true": (_set("step", np.bool_(True)), "attribute step", "not a whole number"),
    "step missing": (_drop("step"), "attribute step", "missing"),
    "records -1": (_set("records", np.int64(-1)), "attribute records", "is -1"),
    "records 0": (_set("records", np.int64(0)), "attribute records", "kept no history"),
    "records 11": (_set("records", np.int64(11)), "attribute records", "is 11"),
    "records 2.5": (_set("records", 2.5), "attribute records", "not a whole number"),
    "records [10, 10]": (_set("records", np.array([10, 10])), "attribute records",
                         "not a whole number"),
    "records missing": (_drop("records"), "attribute records", "missing"),
    "quiet_steps -1": (_set("quiet_steps", np.int64(-1)), "attribute quiet_steps", "is -1"),
    "quiet_steps 9": (_set("quiet_steps", np.int64(9)), "attribute quiet_steps", "patience"),
    "quiet_steps 0.5": (_set("quiet_steps", 0.5), "attribute quiet_steps", "not a whole"),
    "fingerprint other": (_set("fingerprint", "other"), None, "other settings"),
    "fingerprint number": (_set("fingerprint", np.int64(7)), "attribute fingerprint",
                           "not text"),
    "fingerprint array": (_set("fingerprint", np.array([1.0, 2.0])), "attribute fingerprint",
                          "not text"),
    "fingerprint missing": (_drop("fingerprint"), "attribute fingerprint", "missing"),
    "positions x 1e200": (_dataset("positions", lambda X: X * 1e200), "dataset positions",
                          "radii from its place in the input"),
    "positions one far": (_dataset("positions", _far_point), "dataset positions",
                          "point 7 lies"),
    "positions NaN": (_dataset("positions", lambda X: X * np.nan), "dataset positions", "NaN"),
    "positions inf": (_dataset("positions", lambda X: X + np.inf), "dataset positions", "NaN"),
    "positions short": (_dataset("positions", lambda X: X[:-1]), "dataset positions",
                        "has shape (559, 3)"),
    "positions 2 columns": (_dataset("positions", lambda X: X[:, :2]), "dataset positions",
                            "has shape (560, 2)"),
    "positions 3 axes": (_dataset("positions", lambda X: X[None]), "dataset positions",
                         "not 2 axes"),
    "positions integers": (_dataset("positions", lambda X: X.astype(np.int64)),
                           "dataset positions", "not floating-point"),
    "positions text": (_dataset("positions", lambda X: np.array([b"x"] * 3)),
                       "dataset positions", "not floating-point"),
    "positions missing": (_drop("positions"), "dataset positions", "missing"),
    "positions a group": (lambda fh: (_drop("positions")(fh), fh.create_group("positions")),
                          "dataset positions", "not a dataset"),
    "contact_margin NaN": (_set("contact_margin", np.nan), "attribute contact_margin",
                           "not a finite number"),
    "contact_margin 1e300": (_set("contact_margin", 1e300), "attribute contact_margin",
                             "beyond a diameter"),
    "contact_margin 0.5": (_set("contact_margin", 0.5), "attribute contact_margin",
                           "beyond a diameter"),
    "contact_margin text": (_set("contact_margin", "two"), "attribute contact_margin",
                            "not a number"),
    "contact_margin missing": (_drop("contact_margin"), "attribute contact_margin", "missing"),
    "contact_reference x 1e200": (_dataset("contact_reference", lambda S: S * 1e200),
                                  "dataset contact_reference", "from its place in the input"),
    "contact_reference NaN": (_dataset("contact_reference", lambda S: S * np.nan),
                              "dataset contact_reference", "NaN"),
    "contact_reference short": (_dataset("contact_reference", lambda S: S[1:]),
                                "dataset contact_reference", "contact samples"),
    "contact_reference 1 axis": (_dataset("contact_reference", lambda S: S.ravel()),
                                 "dataset contact_reference", "not 2 axes"),
    "contact_reference missing": (_drop("contact_reference"), "dataset contact_reference",
                                  "missing"),
    "lbfgs missing": (_drop("lbfgs"), "group lbfgs", "missing"),
    "lbfgs a dataset": (lambda fh: (_drop("lbfgs")(fh), fh.create_dataset("lbfgs", data=[1.0])),
                        "group lbfgs", "not a group"),
    "lbfgs/s missing": (_drop("lbfgs/s"), "dataset lbfgs/s", "missing"),
    "lbfgs/s NaN": (_dataset("lbfgs/s", lambda s: s * np.nan), "dataset lbfgs/s", "NaN"),
    "lbfgs/s x 1e200": (_dataset("lbfgs/s", lambda s: s * 1e200), "dataset lbfgs/s (pair 0)",
                        "from where it was a step before"),
    "lbfgs/s short rows": (_dataset("lbfgs/s", lambda s: s[:, 1:]), "dataset lbfgs/s",
                           "has shape"),
    "lbfgs/s 1 axis": (_dataset("lbfgs/s", lambda s: s.ravel()), "dataset lbfgs/s",
                       "not 2 axes"),
    "lbfgs 11 pairs": (_lbfgs_pairs(11), "dataset lbfgs/s", "lbfgs_memory = 10"),
    "lbfgs/y negative curvature": (_dataset("lbfgs/y", lambda y: -y), "dataset lbfgs/y",
                                   "curvature"),
    "lbfgs/last_x short": (_dataset("lbfgs/last_x", lambda x: x[:-3]), "dataset lbfgs/last_x",
                           "has shape"),
    "lbfgs/last_x far": (_dataset("lbfgs/last_x", lambda x: x + 5.0), "dataset lbfgs/last_x",
                         "lies"),
    "lbfgs/last_g missing": (_drop("lbfgs/last_g"), "dataset lbfgs/last_g", "missing"),
    "lbfgs/last_g integers": (_dataset("lbfgs/last_g", lambda g: g.astype(np.int32)),
                              "dataset lbfgs/last_g", "not floating-point"),
}


def _raw_cases(raw: bytes) -> dict:
    """name -> bytes of a truncated or garbled checkpoint."""
    out = {f"truncated to {n} bytes": raw[:n]
           for n in (0, 7, 96, 2048, len(raw) // 2, len(raw) - 1)}
    for offset in (0, 8, 40, 100):
        garbled = bytearray(raw)
        garbled[offset:offset + 8] = b"\xff\x13\x00\x7f\xee\x01\x80\x42"
        out[f"garbled at byte {offset}"] = bytes(garbled)
    out["text"] = b"not a checkpoint\n"
    return out


@pytest.fixture(scope="module")
def loading(source):
    """(setup, params, fingerprint) of the settings the runs here use, for yr._load."""
    sf = read_stage_file(source)
    params = dict(stage_defaults("yarn-relax"), **SETTINGS)
    return yr.set_up(sf, params), params, yr.fingerprint(yr.file_sha256(source), params)


def _load(folder: str, loading):
    setup, params, print_ = loading
    return yr._load(os.path.join(folder, CK), os.path.join(folder, "r-history.nc"), setup,
                    params, print_)


def test_the_checkpoint_of_an_interrupted_run_passes_every_check(interrupted, loading):
    ck = _load(interrupted, loading)
    assert (ck.step, ck.records) == (STOP_AT, STOP_AT) and ck.lbfgs is not None


def _edited(interrupted: str, folder, edit) -> str:
    folder = copy_of(interrupted, folder)
    with h5py.File(os.path.join(folder, CK), "r+") as fh:
        edit(fh)
    return folder


@pytest.mark.parametrize("case", sorted(CHECKPOINT_CASES))
def test_a_bad_checkpoint_attribute_or_dataset_is_refused_by_name(interrupted, loading,
                                                                  tmp_path, case):
    edit, element, phrase = CHECKPOINT_CASES[case]
    folder = _edited(interrupted, tmp_path, edit)
    with pytest.raises(SchemaError) as err:
        _load(folder, loading)
    text = str(err.value)
    where = os.path.join(folder, CK) + (f": {element}: " if element else ": ")
    assert text.startswith(where), text
    assert phrase in text, text


def test_a_truncated_or_garbled_checkpoint_is_refused(interrupted, loading, tmp_path):
    raw = open(os.path.join(interrupted, CK), "rb").read()
    folder = copy_of(interrupted, tmp_path)
    for name, data in _raw_cases(raw).items():
        with open(os.path.join(folder, CK), "wb") as fh:
            fh.write(data)
        with pytest.raises(SchemaError) as err:
            _load(folder, loading)
        assert str(err.value).startswith(os.path.join(folder, CK) + ": "), name


@given(offset=st.integers(min_value=0, max_value=1 << 20), length=st.integers(1, 64),
       fill=st.binary(min_size=64, max_size=64), cut=st.booleans())
@settings(max_examples=40, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_a_damaged_checkpoint_is_refused_or_passes_every_check(interrupted, loading, tmp_path,
                                                               offset, length, fill, cut):
    """Property: garbled bytes anywhere, or a cut, give a SchemaError or a checkpoint that
    passes every check (data bytes garbled into other finite numbers in range); nothing
    else escapes."""
    raw = open(os.path.join(interrupted, CK), "rb").read()
    offset %= len(raw)
    data = raw[:offset] if cut else raw[:offset] + fill[:length] + raw[offset + length:]
    folder = str(tmp_path / "fuzz")
    os.makedirs(folder, exist_ok=True)
    copy_of(interrupted, folder)
    with open(os.path.join(folder, CK), "wb") as fh:
        fh.write(data[:len(raw)])
    try:
        _load(folder, loading)
    except SchemaError as err:
        assert str(err).startswith(os.path.join(folder, CK) + ": ")


# the issue's cases, run as make and as a user would
ISSUE_CASES = ["step 1e12", "step [1, 2]", "positions x 1e200", "step -5", "step 3.7",
               "step 29", "records -1", "records 0"]


@pytest.mark.parametrize("case", [*ISSUE_CASES, "truncated"])
def test_resume_refuses_a_bad_checkpoint_and_auto_resume_starts_afresh(
        source, whole, interrupted, tmp_path, case):
    if case == "truncated":
        folder = copy_of(interrupted, tmp_path)
        raw = open(os.path.join(folder, CK), "rb").read()
        with open(os.path.join(folder, CK), "wb") as fh:
            fh.write(raw[:len(raw) // 2])
        element = "is not a readable yarn-relax checkpoint"
    else:
        edit, element, _ = CHECKPOINT_CASES[case]
        folder = _edited(interrupted, tmp_path, edit)
    kept = sorted(os.listdir(folder))
    code, err = relax_cli(source, "-o", tmp_path / "r.h5", *sets(), "--resume")
    assert code == 2 and "Traceback" not in err, err
    assert f"error: {os.path.join(folder, CK)}: {element}" in err
    assert sorted(os.listdir(folder)) == kept               # refused: nothing written
    code, err = relax_cli(source, "-o", tmp_path / "r.h5", *sets(), "--auto-resume")
    assert code == 0, err
    assert f"{os.path.join(folder, CK)}: {element}" in err and "starting afresh" in err
    assert sorted(os.listdir(folder)) == DONE
    assert_whole_history(folder)
    assert np.array_equal(read_stage_file(str(tmp_path / "r.h5")).yarns.point_position, whole)


# ---- the partial history (item 5) --------------------------------------------------------

def _history_cut(fraction):
    def edit(path):
        raw = open(path, "rb").read()
        with open(path, "wb") as fh:
            fh.write(raw[:int(len(raw) * fraction)] if fraction < 1 else raw[:-1])
    return edit


def _history_garbled(path):
    raw = bytearray(open(path, "rb").read())
    raw[4:12] = b"\xff\x13\x00\x7f\xee\x01\x80\x42"
    with open(path, "wb") as fh:
        fh.write(bytes(raw))


def _history_records(count):
    def edit(path):
        w = HistoryWriter(path.replace(".partial", ""), STAGE.history, resume=True)
        w.truncate(count)
        w.close()
    return edit


def _history_swapped(path):
    import netCDF4

    with netCDF4.Dataset(path, "a") as ds:
        ds.variables["step"][3] = 9
        ds.variables["step"][8] = 4


NOT_WHOLE = "the history is not a whole netCDF classic file"
HISTORY_CASES = {
    "truncated to nothing": (_history_cut(0.0), NOT_WHOLE),
    "truncated in the header": (_history_cut(0.05), NOT_WHOLE),
    "truncated in the records": (_history_cut(0.8), NOT_WHOLE),
    "one byte short": (_history_cut(1.0), NOT_WHOLE),
    "garbled": (_history_garbled, NOT_WHOLE),
    "deleted": (os.remove, "there is no history to continue"),
    "5 of 10 records": (_history_records(5),
                        "the history holds 5 records; the checkpoint counts 10"),
    "records out of order": (_history_swapped, "the history's record 4 has step 9, not 4"),
}


@pytest.mark.parametrize("case", sorted(HISTORY_CASES))
def test_resume_continues_only_a_whole_history(source, whole, interrupted, tmp_path, case):
    """--auto-resume starts afresh (saying why) and ends with all 30 records; --resume
    refuses, naming the partial history; neither crashes on netCDF's OSError."""
    edit, phrase = HISTORY_CASES[case]
    folder = copy_of(interrupted, tmp_path)
    partial = os.path.join(folder, PARTIAL)
    edit(partial)
    kept = sorted(os.listdir(folder))
    code, err = relax_cli(source, "-o", tmp_path / "r.h5", *sets(), "--resume")
    assert code == 2 and "Traceback" not in err, err
    assert f"error: {partial}: {phrase}" in err
    assert sorted(os.listdir(folder)) == kept
    code, err = relax_cli(source, "-o", tmp_path / "r.h5", *sets(), "--auto-resume")
    assert code == 0, err
    said = [line for line in err.splitlines() if line.startswith(f"{yr.PROG}: {partial}: ")]
    assert len(said) == 1 and phrase in said[0] and said[0].endswith("; starting afresh"), err
    assert sorted(os.listdir(folder)) == DONE
    assert_whole_history(folder)
    assert np.array_equal(read_stage_file(str(tmp_path / "r.h5")).yarns.point_position, whole)


def test_history_off_continues_the_checkpoint_without_the_partial_history(
        source, whole, interrupted, tmp_path):
    folder = copy_of(interrupted, tmp_path)
    _history_garbled(os.path.join(folder, PARTIAL))
    code, err = relax_cli(source, "-o", tmp_path / "r.h5", *sets(history="false"), "--resume")
    assert code == 0, err
    assert f"resuming at step {STOP_AT}" in err and sorted(os.listdir(folder)) == ["r.h5"]
    assert np.array_equal(read_stage_file(str(tmp_path / "r.h5")).yarns.point_position, whole)


# ---- a refused run (item 7) --------------------------------------------------------------

def test_a_diverging_run_removes_its_checkpoint_and_partial_history(source, tmp_path,
                                                                    monkeypatch):
    """The energy jumps at step 7, after the checkpoint of step 5: the run is refused (exit
    2, "diverges") and leaves nothing behind."""
    step_once = kernel.step_once
    made = []

    def blowing_up(X, model):
        X, record = step_once(X, model)
        made.append(1)
        if len(made) == 7:
            record["energy"] = 1e12
        return X, record

    monkeypatch.setattr(kernel, "step_once", blowing_up)
    code, err = relax_cli(source, "-o", tmp_path / "r.h5", *sets())
    assert code == 2 and "step 7: the energy grew" in err and "diverges" in err, err
    assert len(made) == 7 and os.listdir(tmp_path) == []


# ---- a full disk (item 3, the checkpoint and the history) --------------------------------

def test_a_full_disk_at_a_checkpoint_leaves_nothing(source, tmp_path, monkeypatch):
    """On a 64 KiB file system the history fits and the first checkpoint (its L-BFGS pairs
    are 13 KB each) does not."""
    folder = str(tmp_path / "small")
    with full_disk(folder, 64 * 1024, monkeypatch):
        code, err = relax_cli(source, "-o", os.path.join(folder, "r.h5"), *sets())
        assert code == 2 and "Traceback" not in err, err
        assert f"error: no space left on device: {os.path.join(folder, CK)}" in err
        assert os.listdir(folder) == []


def test_a_full_disk_at_the_history_leaves_nothing(source, tmp_path, monkeypatch):
    folder = str(tmp_path / "small")
    with full_disk(folder, 64 * 1024, monkeypatch):
        with open(os.path.join(folder, "filler"), "wb") as fh:
            fh.write(b"x" * (64 * 1024 - 4096))
        code, err = relax_cli(source, "-o", os.path.join(folder, "r.h5"), *sets())
        assert code == 2 and "Traceback" not in err, err
        assert f"error: no space left on device: {os.path.join(folder, PARTIAL)}" in err
        assert os.listdir(folder) == ["filler"]


# ---- a checkpoint writer killed outright (item 4) ----------------------------------------

KILLED_WRITER = """
import os, sys, time
import numpy as np
from stitchmesh.formats import checkpoint

def stall(tmp, image):                      # half the file written, then wait to be killed
    fd = os.open(tmp, os.O_WRONLY)
    os.write(fd, image[:len(image) // 2])
    os.close(fd)
    print("writing", flush=True)
    time.sleep(600)

checkpoint._write_image = stall
checkpoint.write(sys.argv[1], np.zeros((4, 3)), 1, 1, "f")
"""


def test_a_checkpoint_writer_killed_outright_leaves_a_swept_temporary(source, tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", KILLED_WRITER, str(tmp_path / CK)],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "writing"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    left = os.listdir(tmp_path)
    assert len(left) == 1 and re.fullmatch(rf"\.r-checkpoint\.{proc.pid}\.[^.]+\.tmp\.h5",
                                           left[0]), left
    code, err = relax_cli(source, "-o", tmp_path / "r.h5", *sets(), "--auto-resume")
    assert code == 0, err
    assert sorted(os.listdir(tmp_path)) == DONE


# ---- --help and the docstrings (item 14) -------------------------------------------------

CLAIM = re.compile(r'(\w+) = "([\w-]+)",? the default')
NAMES = {"lbfgs": "L-BFGS", "implicit": "implicit"}


def _flat(text: str) -> str:
    return " ".join(text.split())


def _first_solver(text: str) -> str:
    found = {k: text.find(v) for k, v in NAMES.items() if v in text}
    return min(found, key=found.get)


def test_help_and_docstrings_name_the_declared_defaults(capsys):
    declared = {p.name: p.default for p in STAGE.parameters}
    with pytest.raises(SystemExit):
        yr.main(["--help"])
    help_text = _flat(capsys.readouterr().out)
    texts = {"--help": help_text, "cli": _flat(yr.__doc__), "kernel": _flat(kernel.__doc__),
             "checkpoint": _flat(checkpoint.__doc__), "summary": _flat(STAGE.summary)}
    for name, text in texts.items():
        for key, value in CLAIM.findall(text):
            assert declared[key] == value, (name, key, value)
    for name in ("--help", "kernel"):
        assert dict(CLAIM.findall(texts[name])) == {"solver": declared["solver"],
                                                    "stop_on": declared["stop_on"]}, name
    for name in ("--help", "kernel", "summary"):
        assert _first_solver(texts[name]) == declared["solver"], name
    solver, stop = declared["solver"], declared["stop_on"]
    assert f'Steps: {yr.SOLVERS[solver]} (solver = "{solver}", the default)' in help_text
    assert f'It stops when {yr.STOPPING[stop]} (stop_on = "{stop}", the default' in help_text


def test_the_help_text_follows_the_declarations():
    """Declared the other way round, the help names the other solver and stopping rule."""
    swap = {"solver": "implicit", "stop_on": "max"}
    spec = dataclasses.replace(STAGE, parameters=tuple(
        dataclasses.replace(p, default=swap.get(p.name, p.default)) for p in STAGE.parameters))
    text = _flat(yr.description(spec))
    assert dict(CLAIM.findall(text)) == swap
    assert f'Steps: {yr.SOLVERS["implicit"]} (solver = "implicit", the default); or, with ' \
           f'solver = "lbfgs", {yr.SOLVERS["lbfgs"]}' in text
    assert f'It stops when {yr.STOPPING["max"]} (stop_on = "max", the default' in text
