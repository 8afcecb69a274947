"""Stages as plugins, through make: a stage from another package (tests/plugins/toy_stage, its
own folder and one registration line) runs from pipeline.toml; a program that knows only h5py
stands in for the pattern stage, from a scene's commands table and from the make line, and the
stages after it still run on its file; files a scene's parameters name are Make prerequisites."""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from stitchmesh.formats import read_stage_file

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PLUGINS = os.path.join(ROOT, "tests", "plugins")
PURL_ALL = os.path.join(PLUGINS, "purl_all.py")

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="GNU make is not installed")

SCENE = """
[scenes.{name}]
input = {{ generator = "sheet", width = 0.6, height = 0.4, columns = 3, rows = 2 }}
stitch_size = 0.1
stages = {stages}
outputs = ["vtk"]
{extra}
"""


def make(tmp_path, *goals: str, env: dict | None = None) -> subprocess.CompletedProcess:
    if not os.path.isdir(os.path.join(ROOT, ".venv")):
        pytest.skip("needs the project's .venv (run make once)")
    return subprocess.run(["make", "-C", ROOT, f"CONFIG={tmp_path / 'pipeline.toml'}",
                           f"BUILD={tmp_path / 'build'}", *goals], capture_output=True, text=True,
                          timeout=600, env={**os.environ, **(env or {})})


def write_config(tmp_path, *scenes: str) -> None:
    (tmp_path / "pipeline.toml").write_text("".join(scenes))


def all_files_validate(folder) -> list[str]:
    """Every .h5 under folder read back with full validation; returns their names."""
    names = []
    for path in sorted(glob.glob(os.path.join(folder, "*.h5"))):
        read_stage_file(path)
        names.append(os.path.basename(path))
    return names


def test_a_plugin_stage_runs_from_pipeline_toml_through_make(tmp_path):
    write_config(tmp_path, SCENE.format(name="swatch", stages='["label", "tessellate", "toy"]',
                                        extra="[scenes.swatch.toy]\nscale = 2.0\n"))
    env = {"PYTHONPATH": PLUGINS}
    res = make(tmp_path, "scene-swatch", env=env)
    assert res.returncode == 0, res.stdout + res.stderr
    out = tmp_path / "build" / "swatch"
    assert "stitchmesh-stage toy" in res.stdout
    assert all_files_validate(out) == ["label.h5", "tessellate.h5", "toy.h5"]
    for view in ("toy.vtu", "toy-edges.vtu", "toy-input.vtu"):       # the views it declares
        assert (out / view).exists(), view
    before, after = read_stage_file(str(out / "tessellate.h5")), read_stage_file(str(out / "toy.h5"))
    assert after.attrs["stage"] == "toy"
    extent = np.ptp(before.mesh.vertices, axis=0)
    flat = extent < 1e-12                                         # the sheet's normal axis
    assert flat.sum() == 1
    assert np.allclose(np.ptp(after.mesh.vertices, axis=0)[~flat] / extent[~flat], 2.0)
    # its parameters are checked from its declaration, by name ...
    write_config(tmp_path, SCENE.format(name="swatch", stages='["label", "tessellate", "toy"]',
                                        extra="[scenes.swatch.toy]\nscale = -1.0\n"))
    bad = make(tmp_path, "scene-swatch", env=env)
    assert bad.returncode != 0 and "scenes.swatch.toy.scale" in bad.stderr
    # ... and without the plugin installed the scene is refused, naming the stage
    gone = make(tmp_path, "scene-swatch", env={"PYTHONPATH": ""})
    assert gone.returncode != 0 and "no stage named 'toy' is installed" in gone.stderr
    helped = subprocess.run([os.path.join(ROOT, ".venv", "bin", "stitchmesh-stage"), "toy", "--help"],
                            capture_output=True, text=True, env={**os.environ, **env}, timeout=120)
    assert helped.returncode == 0 and "scale = 1.0" in helped.stdout and "<= 100" in helped.stdout


def test_a_program_written_with_h5py_alone_stands_in_for_a_stage(tmp_path):
    swapped = f'commands = {{ pattern = "{sys.executable} {PURL_ALL} {{input}} {{output}}" }}'
    write_config(tmp_path,
                 SCENE.format(name="own", stages='["label", "tessellate", "pattern", "mesh-relax"]',
                              extra=swapped + "\n[scenes.own.mesh-relax]\nmax_steps = 5\n"),
                 SCENE.format(name="plain", stages='["label", "tessellate", "pattern", "mesh-relax"]',
                              extra="[scenes.plain.mesh-relax]\nmax_steps = 5\n"))
    res = make(tmp_path, "-j2", "scene-own", "scene-plain")
    assert res.returncode == 0, res.stdout + res.stderr
    own, plain = tmp_path / "build" / "own", tmp_path / "build" / "plain"
    assert all_files_validate(own) == ["label.h5", "mesh-relax.h5", "pattern.h5", "tessellate.h5"]
    assert all_files_validate(plain) == ["label.h5", "mesh-relax.h5", "pattern.h5", "tessellate.h5"]
    pattern = read_stage_file(str(own / "pattern.h5"))
    assert pattern.attrs["software"] == "purl-all 1.0"
    names = np.array(pattern.mesh.stitch_type_names)[pattern.mesh.face_stitch_type]
    assert "k" not in set(names) and "p" in set(names)
    relaxed = read_stage_file(str(own / "mesh-relax.h5"))          # the stage after it ran on it
    assert relaxed.attrs["input"].endswith("own/pattern.h5")
    assert (np.array(relaxed.mesh.stitch_type_names)[relaxed.mesh.face_stitch_type] == names).all()
    assert (own / "pattern.vtu").exists() and (own / "mesh-relax-history.nc").exists()
    assert read_stage_file(str(plain / "pattern.h5")).attrs["software"].startswith("stitchmesh")

    # the same program on the make line, called with the built-in stage's arguments, for the
    # scene that names none; the command is a prerequisite, so switching back rebuilds
    res = make(tmp_path, "scene-plain", f"PATTERN={sys.executable} {PURL_ALL}")
    assert res.returncode == 0, res.stdout + res.stderr
    assert PURL_ALL in res.stdout and "--scene plain" in res.stdout
    assert read_stage_file(str(plain / "pattern.h5")).attrs["software"] == "purl-all 1.0"
    assert all_files_validate(plain)[1] == "mesh-relax.h5"
    assert "stitchmesh-mesh-relax" in res.stdout                   # its dependents rebuilt
    res = make(tmp_path, "scene-plain")
    assert res.returncode == 0 and "stitchmesh-pattern" in res.stdout
    assert read_stage_file(str(plain / "pattern.h5")).attrs["software"].startswith("stitchmesh")
    again = make(tmp_path, "scene-plain")
    assert again.returncode == 0 and "stitchmesh-" not in again.stdout


def test_files_named_by_parameters_are_prerequisites(tmp_path):
    (tmp_path / "mine.pattern").write_text("k p\nk p\n")
    write_config(tmp_path, SCENE.format(
        name="swatch", stages='["label", "tessellate", "pattern"]',
        extra='[scenes.swatch.pattern]\nedits = [{ op = "pattern", pattern = "mine.pattern" }]\n'))
    assert make(tmp_path, "scene-swatch").returncode == 0
    out = tmp_path / "build" / "swatch" / "pattern.h5"

    def types():
        m = read_stage_file(str(out)).mesh
        return np.array(m.stitch_type_names)[m.face_stitch_type]

    first = types()
    (tmp_path / "mine.pattern").write_text("p k\np k\n")
    res = make(tmp_path, "scene-swatch")
    assert res.returncode == 0 and "stitchmesh-pattern" in res.stdout, res.stdout
    assert "stitchmesh-tessellate" not in res.stdout
    second = types()
    knit_or_purl = np.isin(first, ["k", "p"])
    assert knit_or_purl.sum() >= 6 and (np.isin(second, ["k", "p"]) == knit_or_purl).all()
    assert (second[knit_or_purl] == np.where(first[knit_or_purl] == "k", "p", "k")).all()
