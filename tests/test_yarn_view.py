"""The yarn view: poly-lines sampled from the Catmull-Rom yarns, with the radius and ids
ParaView's Tube filter and colouring need, closed yarns closed."""

from __future__ import annotations

import json
import os
import shutil
import subprocess

import numpy as np
import pytest

from stitchmesh.formats.mesh import YarnSet
from stitchmesh.formats.vtk import YARN_POINT_ARRAYS, write_vtp, yarns_polydata


def two_yarns() -> YarnSet:
    a = 2 * np.pi * np.arange(8) / 8
    ring = np.stack([np.cos(a), np.sin(a), np.zeros(8)], axis=1)
    line = np.stack([np.linspace(0, 3, 6), np.full(6, 2.0), np.zeros(6)], axis=1)
    pts = np.vstack([ring, line])
    n = 14
    return YarnSet(point_position=pts, point_radius=np.linspace(0.05, 0.1, n),
                   point_face=np.arange(n) // 2, point_weight_offsets=np.zeros(n + 1, np.int64),
                   point_weights=np.zeros(0), point_offset=np.zeros(n),
                   point_loop=np.arange(n) // 4, point_role=np.zeros(n, np.int8),
                   yarn_offsets=np.array([0, 8, 14]), yarn_closed=np.array([True, False]),
                   yarn_kind=np.zeros(2, np.int8), yarn_row=np.zeros(2, np.int32))


def test_view_samples_the_yarns_with_their_arrays(tmp_path):
    import pyvista as pv

    y = two_yarns()
    path = str(tmp_path / "yarns.vtp")
    write_vtp(path, yarns_polydata(y, per_segment=5))
    mesh = pv.read(path)
    assert mesh.n_cells == 2 and set(YARN_POINT_ARRAYS) - {"stitch_type"} <= set(mesh.point_data.keys())
    assert mesh.n_points == 8 * 5 + (6 - 3) * 5 + 1
    r = np.asarray(mesh.point_data["radius"])
    assert r.min() >= 0.05 - 1e-12 and r.max() <= 0.1 + 1e-12
    lines = mesh.lines
    first = lines[1:1 + lines[0]]
    assert lines[0] == 41 and first[0] == first[-1]                  # the ring closes
    assert list(np.asarray(mesh.cell_data["closed"])) == [1, 0]


PVPYTHON = shutil.which("pvpython")


@pytest.mark.skipif(PVPYTHON is None, reason="pvpython is not installed (apt-get install "
                    "paraview); ParaView loading is not checked")
def test_paraview_draws_the_yarn_view_as_tubes(tmp_path):
    path = str(tmp_path / "yarns.vtp")
    write_vtp(path, yarns_polydata(two_yarns()))
    script = os.path.join(os.path.dirname(__file__), "scripts", "pv_arrays.py")
    res = subprocess.run([PVPYTHON, "--force-offscreen-rendering", script, path],
                         capture_output=True, text=True, timeout=300)
    line = next((ln for ln in res.stdout.splitlines() if ln.startswith("JSON")), None)
    assert line, res.stdout + res.stderr
    found = json.loads(line[4:])[path]
    assert found["reader"] == "XMLPolyDataReader" and found["cells"] == 2
    assert set(YARN_POINT_ARRAYS) - {"stitch_type"} <= set(found["point_arrays"])
    assert found["tube_points"] > found["points"]
