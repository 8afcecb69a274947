"""Shared fixtures: built-in meshes, labelled meshes, the shared data folder, the tools."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from stitchmesh.registry import stage_defaults
from stitchmesh.numerics import generators

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHARED_DATA = os.path.normpath(os.path.join(ROOT, "..", "shared", "data"))
BIN = os.path.dirname(sys.executable)

GENERATED = {
    "sheet": lambda: generators.sheet(2.0, 1.5, columns=6, rows=5),
    "tube": lambda: generators.tube(0.5, 2.0, segments=12, rings=6),
    "tapered_tube": lambda: generators.tapered_tube(0.6, 0.3, 2.0, segments=12, rings=6),
    "hat": lambda: generators.hat(0.8, segments=12, rings=5),
}


def pytest_collection_modifyitems(config, items) -> None:
    """The tests that share a module-scoped fixture (a scene built by the stage commands, a
    relaxation) run on one pytest-xdist worker, in an xdist_group named after their module, so
    that ``--dist loadgroup`` builds the fixture once rather than once per worker (it took
    126 s twice for test_determinism's runs); their module's other tests stay free to go to
    any worker. A test's own xdist_group mark is kept."""
    for item in items:
        info = getattr(item, "_fixtureinfo", None)
        if info is None or item.get_closest_marker("xdist_group") is not None:
            continue
        if any(defs and defs[-1].scope == "module" for defs in info.name2fixturedefs.values()):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))


def pytest_configure(config) -> None:
    """Under pytest-xdist (make test with it installed), bring the venv's install stamp up to
    date once, here in the controller, before the workers start: every test that runs
    ``make -C ROOT`` has it as a prerequisite, and with a stale stamp each would otherwise
    start ``pip install`` into the one venv at the same time. Their builds go to folders of
    their own (tmp_path), so nothing else of make's is shared between workers."""
    config.addinivalue_line("markers", "xdist_group(name): run on one pytest-xdist worker with "
                                       "the other tests of its group (--dist loadgroup)")
    if not getattr(config.option, "numprocesses", None) or hasattr(config, "workerinput"):
        return
    stamp, venv = os.path.join(ROOT, ".venv", ".installed"), os.path.join(ROOT, ".venv")
    stale = not os.path.exists(stamp) or (os.path.getmtime(stamp)
                                          < os.path.getmtime(os.path.join(ROOT, "pyproject.toml")))
    if os.path.isdir(venv) and stale and shutil.which("make"):
        subprocess.run(["make", "-C", ROOT, "venv"], check=True, capture_output=True, timeout=1800)


def label_params(**overrides) -> dict:
    params = {k: (list(v) if isinstance(v, list) else v) for k, v in stage_defaults("label").items()}
    params.update(overrides)
    return params


@pytest.fixture(params=sorted(GENERATED))
def generated(request):
    return request.param, GENERATED[request.param]()


def shared_file(*parts: str) -> str:
    path = os.path.join(SHARED_DATA, *parts)
    if not os.path.exists(path):
        pytest.skip(f"{path} is absent (../shared/data is not laid out on this machine)")
    return path


def tool(name: str) -> str:
    path = os.path.join(BIN, name)
    return path if os.path.exists(path) else shutil.which(name)


def run_tool(name: str, *args: str, cwd: str | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([tool(name), *args], cwd=cwd, capture_output=True, text=True, timeout=300)


def label_and_tessellate(folder, config: str) -> tuple[str, str, str]:
    """(pipeline.toml, label.h5, tessellate.h5) of the default scene of ``config``, made in
    ``folder`` by the stage commands."""
    cfg = os.path.join(str(folder), "pipeline.toml")
    with open(cfg, "w") as fh:
        fh.write(config)
    label, tess = os.path.join(str(folder), "label.h5"), os.path.join(str(folder), "tessellate.h5")
    res = run_tool("stitchmesh-label", "--config", cfg, "-o", label)
    assert res.returncode == 0, res.stderr
    res = run_tool("stitchmesh-tessellate", label, "--config", cfg, "-o", tess)
    assert res.returncode == 0, res.stderr
    return cfg, label, tess


SWATCH_CONFIG = ('[pipeline]\ndefault_scene = "s"\n[scenes.s]\n'
                 'input = { generator = "sheet", width = 0.03, height = 0.024, columns = 2, '
                 'rows = 2 }\nunits = "m"\nstitch_size = [0.005, 0.004]\n')


def swatch_yarns(folder) -> tuple[str, str]:
    """(pipeline.toml, yarn-gen.h5) of a small stockinette sheet (560 control points) made
    into yarn in ``folder`` by the stage commands."""
    cfg, _, tess = label_and_tessellate(folder, SWATCH_CONFIG)
    out = os.path.join(str(folder), "yarn-gen.h5")
    res = run_tool("stitchmesh-yarn-gen", tess, "-o", out)
    assert res.returncode == 0, res.stderr
    return cfg, out


def write_obj(path: str, vertices: np.ndarray, offsets: np.ndarray, corners: np.ndarray) -> str:
    with open(path, "w") as fh:
        for v in vertices:
            fh.write("v %.17g %.17g %.17g\n" % tuple(v))
        for f in range(len(offsets) - 1):
            fh.write("f " + " ".join(str(c + 1) for c in corners[offsets[f]:offsets[f + 1]]) + "\n")
    return path
