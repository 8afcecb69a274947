"""The batch report's gauge column (issue 28 item 7): stitches and rows per 10 cm measured on
the scene's last yarn file, along the surface (stitchmesh.fabric.surface_gauge)."""

from __future__ import annotations

import os
import re
import shutil
import types

import numpy as np
import pytest

from conftest import swatch_yarns
from stitchmesh import report
from stitchmesh.catalog import read_checked
from stitchmesh.fabric import surface_gauge
from stitchmesh.formats.hdf5 import KIND_YARN

GAUGE = re.compile(r"^([0-9.]+) sts x ([0-9.]+) rows / 10 cm$")


@pytest.fixture(scope="module")
def yarns(tmp_path_factory) -> str:
    return swatch_yarns(tmp_path_factory.mktemp("yarns"))[1]


def scene(name: str = "s") -> types.SimpleNamespace:
    return types.SimpleNamespace(name=name, input={"generator": "sheet"}, stages=["yarn-gen"],
                                 outputs=[])


def test_the_gauge_of_a_built_scene_is_its_stitch_size(yarns, tmp_path):
    os.makedirs(tmp_path / "s")
    shutil.copy(yarns, tmp_path / "s" / "yarn-gen.h5")
    row = report.scene_row(str(tmp_path), scene())
    stitches, rows = map(float, GAUGE.match(row["gauge"]).groups())
    # the swatch's stitches are 5 x 4 mm: 20 stitches and 25 rows to 10 cm
    assert stitches == pytest.approx(20.0, rel=0.02)
    assert rows == pytest.approx(25.0, rel=0.02)
    assert "gauge" in report.COLUMNS


def test_surface_gauge_follows_the_yarns_not_the_mesh(yarns):
    import dataclasses

    sf = read_checked(yarns, expect=(KIND_YARN,))
    s0, r0 = surface_gauge(sf)
    big = dataclasses.replace(sf.yarns, point_position=sf.yarns.point_position * 1.25)
    s1, r1 = surface_gauge(types.SimpleNamespace(yarns=big, mesh=sf.mesh, attrs=sf.attrs))
    assert s1 == pytest.approx(s0 / 1.25) and r1 == pytest.approx(r0 / 1.25)
    # bent round a cylinder, the distances along the surface hardly change (a chord of a
    # 5 mm step on a 30 mm radius is 0.1 % shorter)
    X = sf.yarns.point_position * 1000.0                       # mm (units "m")
    angle = X[:, 0] / 30.0
    rolled = np.c_[30.0 * np.sin(angle), X[:, 1], 30.0 * (1 - np.cos(angle))] / 1000.0
    bent = dataclasses.replace(sf.yarns, point_position=rolled)
    s2, r2 = surface_gauge(types.SimpleNamespace(yarns=bent, mesh=sf.mesh, attrs=sf.attrs))
    assert s2 == pytest.approx(s0, rel=0.01) and r2 == pytest.approx(r0, rel=0.01)


def test_a_corrupt_yarn_file_fails_its_scene_by_name(yarns, tmp_path):
    os.makedirs(tmp_path / "s")
    data = open(yarns, "rb").read()
    with open(tmp_path / "s" / "yarn-gen.h5", "wb") as fh:
        fh.write(data[: len(data) // 2])
    row = report.scene_row(str(tmp_path), scene())
    assert row["status"] == "failed" and "yarn-gen.h5" in row["failure"]
