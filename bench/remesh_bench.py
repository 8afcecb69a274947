"""remesh: speed on a 50,000-triangle input (issue 14's target: under 10 s on one of these 2-core
machines) with the time of its parts, and the shape of what it makes from every mesh the issue
names: the two-sided Hausdorff distance between the input and the tessellated stitch mesh
(scipy's k-d tree on dense samples, numerics/surface_distance.py) over the input's diagonal
(target under 1 %), and the share of stitch faces whose course width and wale height both lie
within 20 % of the stitch size (target 95 %).

The floor beside the total: the heat method's sparse solves alone (three LU factorisations on
the subdivided mesh), which any time function of this kind pays.

Scaling (issue 27): time and peak memory of remesh on tubes of 50,000, 500,000 and 2 million
triangles (generated, same shape and stitch size, finer and finer), each in a subprocess of
its own whose peak resident memory is read from its rusage (the larger of its own and its
sparse solver's, a forked child whose resident set counts the pages it shares with it:
each child solves while its parent waits); the time split into the sparse
solves (the heat method and the harmonic correction of level borders) and the rest, and the
ratios to the smallest. The 2-million-triangle run takes a few minutes and a few GB.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
SHARED = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data", "arcsim-garments"))
SIZE = (0.006, 0.005)


def _input(name: str):
    from stitchmesh.numerics import generators
    from stitchmesh.sources import read_mesh_file

    if name in generators.GENERATORS:
        return generators.GENERATORS[name]()
    m = read_mesh_file(os.path.join(SHARED, f"{name}.obj"))
    return m.vertices, m.offsets, m.corners


def speed() -> None:
    from stitchmesh.numerics import generators
    from stitchmesh.numerics.heat_geodesic import geodesic_distance
    from stitchmesh.registry import stage_defaults
    from stitchmesh.stages.remesh import kernel

    print("remesh speed (seconds, best of 2; floor = the heat method's solves alone)")
    print(f"{'input':<34} {'triangles':>9} {'fine':>7} {'faces':>6} {'remesh':>7} {'floor':>6} "
          f"{'ratio':>6}  target")
    cases = [("ellipsoid, 224 segments", generators.ellipsoid(0.1, 0.15, 0.1, segments=224),
              [{"point": [0.0, -0.15, 0.0]}]),
             ("branching tube, 135 cells", generators.branching_tube(cells=135),
              [{"lowest": "y"}]),
             ("sweater, hem and cuffs, 180 cells", generators.sweater(cells=180),
              [{"lowest": "y"}, {"point": [0.57, 0.305, 0.0]}, {"point": [-0.57, 0.305, 0.0]}])]
    for name, (v, o, c), seeds in cases:
        params = dict(stage_defaults("remesh"), seeds=seeds)
        best, result = np.inf, None
        for _ in range(2):
            t = time.perf_counter()
            result = kernel.remesh(v, o, c, params, SIZE)
            best = min(best, time.perf_counter() - t)
        T, parent, _ = kernel.prepare(v, o, c)
        across, up = params["face_stitches"]
        Vf, Tf, _ = kernel.refine(v, T, parent, min(across * SIZE[0], up * SIZE[1])
                                  / params["refine"])
        sources = _sources(v, Vf, Tf, seeds)
        floor = np.inf
        for _ in range(2):
            t = time.perf_counter()
            geodesic_distance(Vf, Tf, sources, params["smoothing"])
            floor = min(floor, time.perf_counter() - t)
        ok = "met" if best < 10.0 else "MISSED"
        print(f"{name:<34} {len(T):>9} {len(Tf):>7} {result.mesh.n_faces:>6} {best:>7.2f} "
              f"{floor:>6.2f} {best / floor:>6.1f}  < 10 s: {ok}")
        sys.stdout.flush()


def _sources(v, Vf, Tf, seeds) -> np.ndarray:
    """About the seeds' sources, for the floor's one heat solve: each point seed's nearest
    vertex, each lowest seed's lowest vertices."""
    out = [np.array([int(np.argmin(np.linalg.norm(Vf - s["point"], axis=1)))]) if "point" in s
           else np.flatnonzero(Vf[:, 1] <= Vf[:, 1].min() + 1e-9) for s in seeds]
    return np.unique(np.concatenate(out))


def shape() -> None:
    from stitchmesh.numerics import triangles
    from stitchmesh.numerics.surface_distance import hausdorff
    from stitchmesh.registry import stage_defaults
    from stitchmesh.stages.remesh import kernel
    from stitchmesh.stages.tessellate.kernel import tessellate

    print("remesh shape (stitch size 6 x 5 mm; Hausdorff: input to stitch mesh, over the input's "
          "diagonal, sampled at diagonal / 1000)")
    print(f"{'mesh':<16} {'rows':>5} {'faces':>6} {'stitches':>8} {'Hausdorff %':>11} "
          f"{'size within 20 %':>16}")
    cases = [("cylinder", [{"lowest": "z"}]), ("sleeve", [{"lowest": "x"}]),
             ("pants3", [{"lowest": "y"}]), ("dress4", [{"lowest": "y"}]),
             ("ellipsoid", [{"point": [0.0, -0.15, 0.0]}]), ("branching_tube", [{"lowest": "y"}])]
    for name, seeds in cases:
        try:
            v, o, c = _input(name)
        except Exception as err:                   # ../shared absent
            print(f"{name:<16} not measured: {err}")
            continue
        try:
            r = kernel.remesh(v, o, c, dict(stage_defaults("remesh"), seeds=seeds), SIZE)
            sm = tessellate(r.mesh, SIZE, stage_defaults("tessellate")).mesh
        except Exception as err:
            print(f"{name:<16} failed: {str(err).splitlines()[0][:100]}")
            continue
        diagonal = float(np.linalg.norm(np.ptp(v, axis=0)))
        T1, _ = triangles.fan_triangulate(o, c)
        T2, _ = triangles.fan_triangulate(sm.face_offsets, sm.face_vertices)
        error = hausdorff(v, T1, sm.vertices, T2, diagonal / 1000) / diagonal
        print(f"{name:<16} {r.report['rows']:>5} {r.mesh.n_faces:>6} {sm.n_faces:>8} "
              f"{100 * error:>11.2f} {100 * _size_share(sm):>15.1f}%")
        sys.stdout.flush()


def _size_share(sm) -> float:
    from stitchmesh.formats.schema import SIDE_BOTTOM, SIDE_TOP

    side, face = sm.slot_sides(), sm.slot_faces()
    nxt = np.arange(len(sm.face_vertices)) + 1
    nxt[sm.face_offsets[1:] - 1] = sm.face_offsets[:-1]
    length = np.linalg.norm(sm.vertices[sm.face_vertices[nxt]] - sm.vertices[sm.face_vertices],
                            axis=1)
    course = (side == SIDE_BOTTOM) | (side == SIDE_TOP)
    width = (np.bincount(face[course], weights=length[course], minlength=sm.n_faces)
             / np.maximum(np.bincount(face[course], minlength=sm.n_faces), 1))
    height = np.bincount(face[~course], weights=length[~course], minlength=sm.n_faces) / 2
    return float(((np.abs(width / SIZE[0] - 1) <= 0.2)
                  & (np.abs(height / SIZE[1] - 1) <= 0.2)).mean())


SCALING = (50_000, 500_000, 2_000_000)
CHILD_LIMIT = 1800                     # seconds one scaling run may take before it is reported


def scaling_tube(n: int):
    """A tube of radius 0.5 and height 1 cut into about n triangles of even shape."""
    from stitchmesh.numerics import generators

    segments = int(round(np.sqrt(n / 2 * np.pi)))
    rings = int(round(n / (2 * segments)))
    return generators.tube(0.5, 1.0, segments=segments, rings=rings)


def _scaling_child(n: int) -> None:
    """In a subprocess: remesh scaling_tube(n) once and print one JSON line of its figures."""
    import resource

    from stitchmesh.registry import stage_defaults
    from stitchmesh.stages.remesh import kernel

    v, o, c = scaling_tube(n)
    solves = [0.0]

    def timed(fn):
        def call(*args, **kwargs):
            t = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                solves[0] += time.perf_counter() - t
        return call

    kernel.geodesic_distance = timed(kernel.geodesic_distance)
    kernel.level_borders = timed(kernel.level_borders)
    t = time.perf_counter()
    r = kernel.remesh(v, o, c, dict(stage_defaults("remesh"), seeds=[{"lowest": "y"}]), SIZE)
    total = time.perf_counter() - t
    print(json.dumps({"triangles": 2 * (len(o) - 1), "fine": r.report["fine_triangles"],
                      "faces": r.mesh.n_faces, "rows": r.report["rows"], "seconds": total,
                      "solves": solves[0],
                      "peak_mb": max(resource.getrusage(who).ru_maxrss for who in
                                     (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)) / 1024.0}))


def _run_child(args: list[str]) -> tuple[dict | None, float, str]:
    """(the child's JSON figures or None, its peak resident MB (its own rusage: ru_maxrss, KiB
    on Linux), why it gave none)."""
    proc = subprocess.Popen([sys.executable, os.path.abspath(__file__), *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, STITCHMESH_THREADS="1"))
    try:
        out, err = proc.communicate(timeout=CHILD_LIMIT)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()
        return None, float("nan"), f"over {CHILD_LIMIT} s"
    if proc.returncode != 0:
        return None, float("nan"), (err.strip().splitlines() or [f"exit {proc.returncode}"])[-1]
    r = json.loads(out.strip().splitlines()[-1])
    return r, r["peak_mb"], ""


def scaling(sizes=SCALING) -> None:
    print("remesh scaling (tubes r 0.5 m, 1 m tall; stitch 6 x 5 mm; one run each in its own "
          "process; fine = after subdivision (the 50,000 are subdivided); solves = heat method + "
          "level-border correction (four sparse LU); peak = resident memory)")
    print(f"{'triangles':>10} {'fine':>10} {'faces':>6} {'seconds':>8} {'solves':>7} "
          f"{'rest':>6} {'peak MB':>8} {'x tris':>7} {'x fine':>7} {'x time':>7} {'x peak':>7}")
    base = None
    for n in sizes:
        r, peak, why = _run_child(["--scaling-child", str(n)])
        if r is None:
            print(f"{n:>10} not measured: {why}")
            sys.stdout.flush()
            continue
        if base is None:
            base = (r["triangles"], r["seconds"], peak, r["fine"])
        print(f"{r['triangles']:>10} {r['fine']:>10} {r['faces']:>6} {r['seconds']:>8.1f} "
              f"{r['solves']:>7.1f} {r['seconds'] - r['solves']:>6.1f} {peak:>8.0f} "
              f"{r['triangles'] / base[0]:>7.1f} {r['fine'] / base[3]:>7.1f} "
              f"{r['seconds'] / base[1]:>7.1f} "
              f"{peak / base[2]:>7.1f}")
        sys.stdout.flush()


def report() -> None:
    speed()
    print()
    shape()
    print()
    scaling()


if __name__ == "__main__":
    if sys.argv[1:2] == ["--scaling-child"]:
        _scaling_child(int(sys.argv[2]))
    elif sys.argv[1:2] == ["--scaling"]:
        scaling(tuple(int(a) for a in sys.argv[2:]) or SCALING)
    else:
        report()
