"""Results do not depend on the thread count (issue 27 item 13, docs/DETERMINISM.md): the
compiled kernels' parallel sums are taken over fixed chunks in a fixed order, and OpenBLAS is
held to one thread where its sums would move with its thread count. In process, every parallel
kernel of mesh-relax gives the same bits on one thread and on two; a small scene's mesh-relax,
yarn-gen and yarn-relax, run as commands with STITCHMESH_THREADS (and OpenBLAS's threads) 1
and 2, write the same datasets bit for bit and take the same steps."""

from __future__ import annotations

import json
import os
import subprocess

import h5py
import numba
import numpy as np
import pytest

from conftest import label_and_tessellate, tool
from stitchmesh.formats.history import read_history
from stitchmesh.numerics import mcg
from stitchmesh.stages.mesh_relax import forces, solver

COUNTS = (1, 2)
two_threads = pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2,
                                 reason="numba has one thread here")


def at_threads(n: int, fn):
    """fn() with numba on n threads (the count restored after)."""
    kept = numba.get_num_threads()
    numba.set_num_threads(n)
    try:
        return fn()
    finally:
        numba.set_num_threads(kept)


def random_system(seed: int = 0, n: int = 6000):
    """A product data tuple (solver.system_data's layout) over n vertices with random elements,
    enough of each kind for several chunks and blocks."""
    rng = np.random.default_rng(seed)
    pick = lambda m, k: rng.integers(0, n, (m, k)).astype(np.int64)   # noqa: E731
    unit = lambda m: (lambda u: u / np.linalg.norm(u, axis=1)[:, None])(  # noqa: E731
        rng.standard_normal((m, 3)))
    springs, struts, shear, corners = pick(9000, 2), pick(3000, 3), pick(6000, 3), pick(800, 3)
    elements = len(springs) + len(struts) + len(shear) + len(corners)
    bufs = np.zeros((solver.chunk_count(elements), n, 3))
    assert bufs.shape[0] >= 2
    return (0.7, springs, unit(len(springs)), rng.random(len(springs)), rng.random(len(springs)),
            struts, unit(len(struts)), rng.random(len(struts)), rng.random(len(struts)), shear,
            rng.standard_normal((len(shear), 9)), 0.2, corners,
            rng.standard_normal((len(corners), 9)), rng.random(len(corners)), bufs)


@two_threads
def test_the_system_product_and_the_cg_sums_are_the_same_bits_at_every_thread_count():
    data = random_system()
    n = data[-1].shape[1]
    rng = np.random.default_rng(1)
    v, w = rng.standard_normal((n, 3)), rng.standard_normal((n, 3))
    diag = 1.0 + np.abs(w)

    def product():
        out = np.empty_like(v)
        solver.system_product(data, v, out)
        return out

    def advance():
        x, r, s = v.copy(), w.copy(), np.empty_like(v)
        delta = mcg._advance(x, r, s, w, v, diag, 0.3)
        return np.concatenate([x.ravel(), r.ravel(), s.ravel(), [delta]])

    for fn in (product, lambda: np.array([mcg._dot(v, w)]), advance):
        one, two = at_threads(1, fn), at_threads(2, fn)
        assert one.tobytes() == two.tobytes()


@two_threads
def test_the_line_search_energy_is_the_same_bits_at_every_thread_count():
    data = random_system(2)
    n = data[-1].shape[1]
    rng = np.random.default_rng(3)
    X = rng.standard_normal((n, 3)) * 3.0
    springs, struts, shear, corners = data[1], data[5], data[9], data[12]
    normal = (lambda u: u / np.linalg.norm(u, axis=1)[:, None])(rng.standard_normal((n, 3)))
    area0 = np.zeros(len(corners))
    forces.corner_areas(X, normal, corners, area0)
    area0 *= 1.5                                      # every guarded corner inside the barrier
    rest, strut_rest = 0.5 + rng.random(len(springs)), 1.0 + rng.random(len(struts))

    def energy():
        return forces.energy_only(X, springs, rest, 2.0, struts, strut_rest, 2.0, shear, 0.2,
                                  normal, corners, area0, 0.1, 0.9)
    one, two = at_threads(1, energy), at_threads(2, energy)
    assert np.isfinite(one) and np.float64(one).tobytes() == np.float64(two).tobytes()


# ---- a scene's stages as commands, at one thread and at two ---------------------------------

CONFIG = """
[pipeline]
default_scene = "s"
[scenes.s]
input = { generator = "tube", radius = 0.03, height = 0.06, segments = 16, rings = 6 }
units = "m"
stitch_size = [0.005, 0.004]
stages = ["label", "tessellate", "mesh-relax", "yarn-gen", "yarn-relax"]
"""
STAGES = (("stitchmesh-mesh-relax", "tessellate.h5", "mesh-relax.h5"),
          ("stitchmesh-yarn-gen", "mesh-relax.h5", "yarn-gen.h5"),
          ("stitchmesh-yarn-relax", "yarn-gen.h5", "yarn-relax.h5"))


def run_stage(name: str, source: str, target: str, folder, cfg: str, threads: int) -> None:
    """One stage as a command in ``folder`` (relative names: the same attributes) with
    STITCHMESH_THREADS and the BLAS thread variables at ``threads``, as ``make batch`` sets them."""
    env = dict(os.environ, STITCHMESH_THREADS=str(threads), OPENBLAS_NUM_THREADS=str(threads),
               OMP_NUM_THREADS=str(threads), SOURCE_DATE_EPOCH="1700000000",
               NUMBA_NUM_THREADS=str(max(COUNTS)))     # two threads even on one core
    res = subprocess.run([tool(name), source, "--config", cfg, "-o", target], cwd=folder,
                         env=env, capture_output=True, text=True, timeout=1800)
    assert res.returncode == 0, res.stderr


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """{threads: its folder}: each folder holds the scene's stage files made at that count, each
    stage from the one before it in the same folder; and {("<file> from one input", threads):
    its folder}: yarn-gen's and yarn-relax's file made at that count from the input file the
    one-thread run made."""
    base = tmp_path_factory.mktemp("determinism")
    cfg, _, tess = label_and_tessellate(base, CONFIG)
    out = {}
    for n in COUNTS:
        folder = out[n] = base / f"threads-{n}"
        folder.mkdir()
        os.symlink(tess, folder / "tessellate.h5")
        for name, source, target in STAGES:
            run_stage(name, source, target, folder, cfg, n)
    for n in COUNTS:
        for name, source, target in STAGES[1:]:
            folder = out[f"{target} from one input", n] = base / f"{target}-{n}"
            folder.mkdir()
            os.symlink(out[COUNTS[0]] / source, folder / source)
            run_stage(name, source, target, folder, cfg, n)
    return out


def bits(a) -> bytes:
    """The bytes of a numeric array, or the text of a string array."""
    a = np.asarray(a)
    return repr(a.tolist()).encode() if a.dtype.kind in "OSU" else a.tobytes()


def datasets(path) -> dict:
    """name -> array of every dataset of an HDF5 file."""
    found = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: found.__setitem__(name, obj[()])
                     if isinstance(obj, h5py.Dataset) else None)
    return found


def attributes(path) -> dict:
    """'group@name' -> value of every attribute, stage_parameters parsed."""
    found = {}
    with h5py.File(path, "r") as f:
        def take(name, obj):
            for k, v in obj.attrs.items():
                found[f"{name}@{k}"] = json.loads(v) if k == "stage_parameters" else str(v)
        take("/", f)
        f.visititems(take)
    return found


@pytest.mark.parametrize("stage", [s[2] for s in STAGES])
def test_a_scene_s_stage_files_hold_the_same_bits_at_one_thread_and_two(runs, stage):
    one, two = (datasets(runs[n] / stage) for n in COUNTS)
    assert sorted(one) == sorted(two)
    differ = [k for k in one if bits(one[k]) != bits(two[k])]
    assert differ == []
    a, b = (attributes(runs[n] / stage) for n in COUNTS)
    # mesh-relax records the thread count it used, so the later stages record another input
    # checksum; nothing else may differ
    for attrs, n in ((a, COUNTS[0]), (b, COUNTS[1])):
        if stage == "mesh-relax.h5":
            assert attrs["/@stage_parameters"].pop("threads") == n
        else:
            attrs.pop("/@input_sha256")
    assert a == b


@pytest.mark.parametrize("stage", ["yarn-gen.h5", "yarn-relax.h5"])
def test_the_yarn_stages_write_the_same_bytes_from_the_same_input(runs, stage):
    one, two = (runs[f"{stage} from one input", n] / stage for n in COUNTS)
    assert one.read_bytes() == two.read_bytes()


TIMINGS = ("wall_time", "seconds_")       # history variables that are clock readings


@pytest.mark.parametrize("history", ["mesh-relax-history.nc", "yarn-relax-history.nc"])
def test_the_relaxations_take_the_same_steps(runs, history):
    (one, _), (two, _) = (read_history(str(runs[n] / history)) for n in COUNTS)
    assert len(one["step"]) == len(two["step"]) > 1
    assert sorted(one) == sorted(two)
    for name in one:
        if not name.startswith(TIMINGS):
            assert bits(one[name]) == bits(two[name]), name
