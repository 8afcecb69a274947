"""stitchmesh-checks: the yarn checks of a built scene pass on a relaxed swatch, and each one
fails where it must: a mirrored relaxed state (every crossing flipped), a torn yarn, yarns
sunk into each other, another scene's yarns; a folder without yarns is refused; the closest approach is the true distance of
two crossing yarns."""

from __future__ import annotations

import json
import os
import shutil

import h5py
import numpy as np
import pytest

from conftest import label_and_tessellate, run_tool
from stitchmesh.checks import yarns as yc

CONFIG = ('[pipeline]\ndefault_scene = "s"\n[scenes.s]\n'
          'input = { generator = "sheet", width = 0.03, height = 0.024, columns = 2, rows = 2 }\n'
          'units = "m"\nstitch_size = [0.005, 0.004]\n[scenes.s.yarn-relax]\nmax_steps = 400\n')


@pytest.fixture(scope="module")
def relaxed(tmp_path_factory):
    """A scene folder with a 6 x 6 stockinette swatch's yarn-gen.h5 and yarn-relax.h5."""
    folder = tmp_path_factory.mktemp("scene")
    cfg, _, tess = label_and_tessellate(folder, CONFIG)
    gen, rel = str(folder / "yarn-gen.h5"), str(folder / "yarn-relax.h5")
    assert run_tool("stitchmesh-yarn-gen", tess, "-o", gen).returncode == 0
    res = run_tool("stitchmesh-yarn-relax", gen, "--config", cfg, "-o", rel)
    assert res.returncode == 0, res.stderr
    return folder


def _copy(relaxed, tmp_path, edit=None) -> str:
    folder = tmp_path / "scene"
    folder.mkdir()
    for name in ("yarn-gen.h5", "yarn-relax.h5"):
        shutil.copy(relaxed / name, folder / name)
    if edit is not None:
        with h5py.File(folder / "yarn-relax.h5", "r+") as fh:
            X = fh["yarns/point_position"][...]
            r = float(np.median(fh["yarns/point_radius"][...]))
            fh["yarns/point_position"][...] = edit(X, r)
    return str(folder)


def test_a_relaxed_swatch_passes_every_check(relaxed, tmp_path):
    folder = _copy(relaxed, tmp_path)
    res = run_tool("stitchmesh-checks", folder)
    assert res.returncode == 0, res.stderr
    with open(os.path.join(folder, "checks.json")) as fh:
        result = json.load(fh)
    assert result["ok"] and result["problems"] == []
    assert result["crossings_checked"] > 100 and result["crossings_flipped"] == 0
    assert 0 <= result["deepest_penetration"] <= yc.MAX_PENETRATION
    assert not os.path.exists(os.path.join(folder, "checks-failed.json"))


def test_a_mirrored_relaxed_state_flips_every_crossing_and_fails(relaxed, tmp_path):
    """Mirroring turns every crossing's sign (a pull-through at each), and nothing else: the
    yarns stay continuous and as far apart."""
    folder = _copy(relaxed, tmp_path, lambda X, r: X * [1.0, 1.0, -1.0])
    res = run_tool("stitchmesh-checks", folder)
    assert res.returncode == 1
    assert "yarn-relax.h5" in res.stderr and "changed sides" in res.stderr
    with open(os.path.join(folder, "checks-failed.json")) as fh:
        result = json.load(fh)
    assert result["crossings_flipped"] == result["crossings_checked"] > 100
    assert len(result["problems"]) == 1
    assert not os.path.exists(os.path.join(folder, "checks.json"))


def _tear(X, r):
    X = X.copy()
    X[len(X) // 2] += [0.0, 0.0, 50 * r]
    return X


def _sink(X, r):
    """One yarn's middle third moved onto the points of the yarn beside it, 0.2 radii off."""
    X = X.copy()
    n = len(X)
    a, b = n // 3, n // 3 + 40
    tree = __import__("scipy.spatial", fromlist=["cKDTree"]).cKDTree(X)
    # the nearest point of another piece of yarn (more than 40 points along it away)
    d, j = tree.query(X[a:b], k=40)
    far = np.abs(j - np.arange(a, b)[:, None]) > 60
    k = int(np.argmin(np.where(far, d, np.inf).min(axis=1)))
    i = int(j[k][far[k]][0])
    X[a + k] = X[i] + [0.2 * r, 0.0, 0.0]
    return X


@pytest.mark.parametrize("edit, says", [(_tear, "torn open"), (_sink, "sink")])
def test_a_torn_or_sunken_yarn_fails_naming_the_file(relaxed, tmp_path, edit, says):
    folder = _copy(relaxed, tmp_path, edit)
    res = run_tool("stitchmesh-checks", folder)
    assert res.returncode == 1, res.stderr
    assert says in res.stderr and "yarn-relax.h5" in res.stderr


def test_yarns_of_another_scene_and_a_missing_file_are_refused(relaxed, tmp_path):
    """A yarn-relax.h5 that holds other yarns than yarn-gen.h5 (here the yarns of a wider
    swatch) fails; a folder without yarn-gen.h5 is refused (exit 2) with a fix."""
    other = tmp_path / "other"
    other.mkdir()
    _, _, tess = label_and_tessellate(other, CONFIG.replace("width = 0.03", "width = 0.04"))
    folder = tmp_path / "scene"
    folder.mkdir()
    shutil.copy(relaxed / "yarn-gen.h5", folder / "yarn-gen.h5")
    res = run_tool("stitchmesh-yarn-gen", tess, "-o", str(folder / "yarn-relax.h5"))
    assert res.returncode == 0, res.stderr
    res = run_tool("stitchmesh-checks", str(folder))
    assert res.returncode == 1 and "not those of" in res.stderr
    res = run_tool("stitchmesh-checks", str(other))         # no yarn-gen.h5
    assert res.returncode == 2 and "yarn-gen.h5" in res.stderr and "fix:" in res.stderr
    relaxed_copy = folder / "yarn-relax.h5"                 # a file cut short: exit 2, named
    relaxed_copy.write_bytes((relaxed / "yarn-relax.h5").read_bytes()[:5000])
    res = run_tool("stitchmesh-checks", str(folder))
    assert res.returncode == 2 and "yarn-relax.h5" in res.stderr and "truncated" in res.stderr
    assert not (folder / "checks.json").exists() and not (folder / "checks-failed.json").exists()


def test_the_closest_approach_of_two_crossing_yarns_is_their_distance():
    """Two straight yarns crossing at right angles 1.5 radii apart (centre lines): 0.75 of a
    diameter; each yarn's own samples are neighbours, not an approach."""
    t = np.linspace(-20, 20, 15)
    a = np.column_stack([t, np.zeros_like(t), np.zeros_like(t)])
    b = np.column_stack([np.zeros_like(t), t, np.full_like(t, 1.5)])
    X = np.vstack([a, b])
    got = yc.closest_approach(X, np.array([0, 15, 30]), np.array([False, False]), 1.0)
    assert abs(got - 0.75) < 1e-6
    alone = yc.closest_approach(a, np.array([0, 15]), np.array([False]), 1.0)
    assert alone == np.inf
