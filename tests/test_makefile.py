"""The Makefile pipeline: builds a scene, reruns a stage only when its input or parameters
change, builds all scenes under -j, and leaves nothing behind when a stage fails."""

from __future__ import annotations

import json
import os
import shutil
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

CONFIG = """
[pipeline]
default_scene = "one"

[scenes.one]
input = { generator = "sheet", columns = 3, rows = 2 }
stitch_size = 0.1

[scenes.two]
input = { generator = "tube", segments = 6, rings = 2 }
stitch_size = 0.1
outputs = []

[scenes.bad]
input = { generator = "sheet", columns = 3, rows = 3 }
stitch_size = 0.1
[scenes.bad.label]
seeds = [{ lowest = "y", extent = "loop" }]
"""

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="GNU make is not installed")


def make(tmp_path, *goals: str) -> subprocess.CompletedProcess:
    venv = os.path.join(ROOT, ".venv")
    if not os.path.isdir(venv):
        pytest.skip("needs the project's .venv (run make once)")
    return subprocess.run(["make", "-C", ROOT, f"CONFIG={tmp_path / 'pipeline.toml'}",
                           f"BUILD={tmp_path / 'build'}", *goals],
                          capture_output=True, text=True, timeout=300)


# scene one with two stages: enough to see what reruns and what a named scene makes (the
# whole pipeline is built by the make scenes test)
TWO_STAGES = CONFIG.replace("stitch_size = 0.1\n", 'stitch_size = 0.1\nstages = ["label", '
                            '"tessellate"]\n', 1)


def test_scene_builds_and_reruns_only_on_change(tmp_path):
    config = TWO_STAGES
    (tmp_path / "pipeline.toml").write_text(config)
    res = make(tmp_path, "scene")
    assert res.returncode == 0, res.stderr + res.stdout
    out = tmp_path / "build" / "one"
    for name in ("label.h5", "label.vtu", "label-edges.vtu"):
        assert (out / name).exists(), name
    # make ends by saying what the scene made and how to open it
    assert f"built in {out}/" in res.stdout and "open in ParaView: paraview " in res.stdout
    opener = out / "open-in-paraview.py"                  # every stage at once (pvpython)
    assert f"paraview --script={opener}" in res.stdout
    text = opener.read_text()
    compile(text, str(opener), "exec")
    assert "('label.vtu', ('CELLS', 'row'), False)" in text
    mtime = (out / "label.h5").stat().st_mtime_ns
    again = make(tmp_path, "scene")
    assert "stitchmesh-label" not in again.stdout
    assert (out / "label.h5").stat().st_mtime_ns == mtime
    # an edit elsewhere in pipeline.toml does not rebuild scene one ...
    (tmp_path / "pipeline.toml").write_text(config.replace("segments = 6", "segments = 7"))
    res = make(tmp_path, "scene")
    assert res.returncode == 0 and "stitchmesh-label" not in res.stdout
    # ... a change of its own parameters does
    (tmp_path / "pipeline.toml").write_text(config.replace("rows = 2 }", "rows = 3 }", 1))
    res = make(tmp_path, "scene")
    assert res.returncode == 0 and "stitchmesh-label" in res.stdout
    # a scene's build folder deleted by hand (its parameter stamps with it) is built again
    shutil.rmtree(out)
    res = make(tmp_path, "scene")
    assert res.returncode == 0, res.stderr
    assert (out / "label.h5").exists() and (out / "label.params").exists()


def test_named_scene_outputs_and_failure(tmp_path):
    (tmp_path / "pipeline.toml").write_text(TWO_STAGES)
    res = make(tmp_path, "-j2", "scene-one", "scene-two")
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "build" / "two" / "label.h5").exists()
    assert not (tmp_path / "build" / "two" / "label.vtu").exists()  # the scene asks for no VTK
    bad = make(tmp_path, "SCENE=bad")
    assert bad.returncode != 0 and "exactly two wale edges" in bad.stderr
    assert not (tmp_path / "build" / "bad" / "label.h5").exists()
    assert (tmp_path / "build" / "bad" / "label-error.vtu").exists()


def test_make_scenes_builds_the_others_past_a_failure_and_reports_it(tmp_path):
    """make -j2 scenes: the failing scene does not stop the others; the batch report (Markdown
    and CSV) gives every scene's figures read back from its files, the failed one's stage and
    error line, and the paper's Table 2 row beside the scene that names it."""
    import csv

    from stitchmesh.paper_table import TABLE2

    config = CONFIG.replace('[scenes.one]\n', '[scenes.one]\npaper = "Glove (Fig.18)"\n'
                                               'outputs = ["vtk", "checks"]\n')
    config = config.replace("outputs = []", 'outputs = []\nstages = ["label", "tessellate"]')
    (tmp_path / "pipeline.toml").write_text(config)
    res = make(tmp_path, "-j2", "scenes")
    assert res.returncode != 0                                  # one scene failed ...
    build = tmp_path / "build"
    assert (build / "one" / "mesh-relax.h5").exists()           # ... the others were built
    assert (build / "two" / "tessellate.h5").exists()
    assert "FAILED bad: label:" in res.stderr
    rows = {r["scene"]: r for r in csv.DictReader(open(build / "report.csv"))}
    assert rows["one"]["status"] == "ok" and rows["two"]["status"] == "ok"
    assert rows["bad"]["status"] == "failed"
    assert "exactly two wale edges" in rows["bad"]["failure"]
    for name in ("one", "two"):
        record = json.loads((build / name / "label.run.json").read_text())
        assert record["exit"] == 0 and record["seconds"] > 0 and record["peak_memory_bytes"] > 0
        assert "label" in rows[name]["stages"] and float(rows[name]["seconds"]) > 0
    from stitchmesh.formats import read_stage_file

    faces = read_stage_file(str(build / "one" / "mesh-relax.h5")).mesh.n_faces
    assert int(rows["one"]["stitch_faces"]) == faces
    assert int(rows["one"]["mesh_relax_steps"]) > 0 and rows["one"]["inverted_faces"] == "0"
    assert int(rows["one"]["control_points"]) > 0 and int(rows["one"]["yarn_relax_steps"]) > 0
    assert rows["two"]["control_points"] == ""                   # it has no yarn stages
    md = (build / "report.md").read_text()
    assert "2 of 3 scenes built; 1 failed." in md
    assert f"| one | Glove (Fig.18) | {TABLE2['Glove (Fig.18)'][0]:,} | {faces:,} | " \
           f"{faces / TABLE2['Glove (Fig.18)'][0]:.2f} |" in md
    # the yarn checks ran for the scene that asks for them, and passed
    checks = json.loads((build / "one" / "checks.json").read_text())
    assert checks["ok"] and rows["one"]["checks"] == "passed"
    assert rows["one"]["crossings_flipped"] == f"0 of {checks['crossings_checked']}"
    assert float(rows["one"]["deepest_penetration"]) <= checks["penetration_bound"]
    assert rows["two"]["checks"] == "" and not (build / "two" / "checks.json").exists()
    # a stage file cut short after the build: the report names it instead of calling it ok
    path = build / "two" / "tessellate.h5"
    path.write_bytes(path.read_bytes()[:200])
    subprocess.run([os.path.join(ROOT, ".venv", "bin", "python"), "-m", "stitchmesh.report",
                    "--config", str(tmp_path / "pipeline.toml"), "--build", str(build),
                    "--scenes", "one", "two", "bad"], capture_output=True, text=True, check=False)
    rows = {r["scene"]: r for r in csv.DictReader(open(build / "report.csv"))}
    assert rows["two"]["status"] == "failed"
    assert str(path) in rows["two"]["failure"] and "unreadable" in rows["two"]["failure"]


RELAX_CONFIG = """
[pipeline]
default_scene = "relax"

[scenes.relax]
input = { generator = "sheet", width = 0.03, height = 0.024, columns = 2, rows = 2 }
units = "m"
stitch_size = [0.005, 0.004]
stages = ["label", "tessellate", "yarn-gen", "yarn-relax"]
outputs = []

[scenes.relax.yarn-relax]
max_steps = 80
tolerance = 1e-12
checkpoint_every = 1
"""


def test_make_after_an_interrupted_relaxation_resumes_it(tmp_path):
    """Ctrl-C (SIGINT to make's process group) while yarn-relax runs leaves a checkpoint and
    no output; the next make continues from the checkpoint instead of starting over, and the
    history runs on without a gap."""
    import signal
    import time

    import netCDF4

    from stitchmesh.formats import read_stage_file

    (tmp_path / "pipeline.toml").write_text(RELAX_CONFIG)
    out = tmp_path / "build" / "relax"
    checkpoint = out / "yarn-relax-checkpoint.h5"
    venv = os.path.join(ROOT, ".venv")
    if not os.path.isdir(venv):
        pytest.skip("needs the project's .venv (run make once)")
    proc = subprocess.Popen(["make", "-C", ROOT, f"CONFIG={tmp_path / 'pipeline.toml'}",
                             f"BUILD={tmp_path / 'build'}", "scene"], start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    while not checkpoint.exists() and proc.poll() is None:     # the event, however long it takes
        time.sleep(0.05)
    assert checkpoint.exists(), "yarn-relax wrote no checkpoint"
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0, "the run ended before the signal"
    assert "--resume" in err and checkpoint.exists()
    assert not (out / "yarn-relax.h5").exists()

    res = make(tmp_path, "scene")
    assert res.returncode == 0, res.stderr
    assert "resuming at step" in res.stderr
    assert "stitchmesh-label" not in res.stdout          # the finished stages are not redone
    assert not checkpoint.exists()
    params = read_stage_file(str(out / "yarn-relax.h5")).stage_parameters
    with netCDF4.Dataset(str(out / "yarn-relax-history.nc")) as nc:
        steps = nc["step"][:].tolist()
    assert steps == list(range(1, 81))
    assert params["steps"] == 80 and params["converged"] is False
