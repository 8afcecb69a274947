"""Pull-through benchmarks (paper 6.3):

1. Our bounding-sphere detector against ipctk's Tight-Inclusion edge-edge CCD (PyPI, MIT) on
   the same candidate segment pairs, taken from a real relaxation step of a cable swatch, and
   from the same step made 40 times longer (so that yarns do pass through each other). ipctk
   handles straight edges only, so each Catmull-Rom segment is given to it as a polyline of
   POLY edges (every edge pair of two segments tested; a segment pair collides if any does).
   Printed: pairs per second of each, and every pair ipctk finds colliding must be caught by
   ours (a miss is printed with its distance).
2. Safe bounds (Eq. 8 to 10): the share of pair tests skipped and the detector's time with
   and without them over a relaxation of a garment-sized tube.
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from timing import best_of  # noqa: E402

from stitchmesh.numerics import pullthrough as pt
from stitchmesh.numerics import yarn_energy as ye
from stitchmesh.numerics.yarn_energy import DIAMETER
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.yarn_relax import kernel
from stitchmesh.stages.yarn_relax.guard import PullThroughGuard

POLY = 8                       # straight edges per Catmull-Rom segment given to ipctk
IPCTK_TOLERANCE = 1e-3         # NOTES.md: 1e-6 costs 35 ms per colliding pair
AMPLIFY = 40.0
RANDOM_MOTION = 3.0            # RMS of random control point motions (radii): crossings happen
IPCTK_MAX_PAIRS = 30_000       # ipctk tests every candidate pair up to this many


def captured_step(y, mesh, steps: int, params: dict):
    """(X, dX, guard) of the step after ``steps`` steps of a relaxation: the motion the
    detector was given (solved, rate-limited)."""
    from stitchmesh.stages.yarn_relax.setup import make_shape

    X0 = y.point_position / float(np.median(y.point_radius))
    topo = ye.topology(y.yarn_offsets, y.yarn_closed, X0, params["rest_scale"])
    border = np.unique(mesh.edge_faces[mesh.edge_faces[:, 1] < 0, 0])
    c = kernel.Constraint(kernel.border_groups(y.point_loop, y.point_face, border)
                          if len(border) else [])
    seen = {}
    original = PullThroughGuard.limit

    def spy(self, X, dX):
        seen["X"], seen["dX"], seen["guard"] = X.copy(), dX.copy(), self
        return original(self, X, dX)

    PullThroughGuard.limit = spy
    try:
        kernel.relax(X0, topo, dict(params, max_steps=steps + 1, tolerance=1e-12), c,
                     shape=make_shape(y, mesh, X0, params))
    finally:
        PullThroughGuard.limit = original
    return seen["X"], seen["dX"], seen["guard"], topo


def polyline_points(X, controls, n):
    """(C, n + 1, 3) points of every segment at t = k / n (Catmull-Rom, written out)."""
    t = np.linspace(0, 1, n + 1)[:, None, None]
    p0, p1, p2, p3 = (X[controls[:, k]][None] for k in range(4))
    pts = 0.5 * (2 * p1 + (p2 - p0) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t ** 2
                 + (3 * p1 - p0 - 3 * p2 + p3) * t ** 3)
    return np.transpose(pts, (1, 0, 2))


def ipctk_pairs(X, dX, controls, pairs, limit: int | None = None):
    """(collides (n,) bool, seconds) of ipctk's CCD on the segments' polylines."""
    import ipctk

    ccd = ipctk.TightInclusionCCD(tolerance=IPCTK_TOLERANCE)
    if limit is not None:
        pairs = pairs[:limit]
    A0 = polyline_points(X, controls, POLY)
    A1 = polyline_points(X + dX, controls, POLY)
    out = np.zeros(len(pairs), bool)
    t0 = time.perf_counter()
    for k, (a, b) in enumerate(pairs):
        hit = False
        for i in range(POLY):
            for j in range(POLY):
                if ccd.edge_edge_ccd(A0[a, i], A0[a, i + 1], A0[b, j], A0[b, j + 1],
                                     A1[a, i], A1[a, i + 1], A1[b, j], A1[b, j + 1])[0]:
                    hit = True
                    break
            if hit:
                break
        out[k] = hit
    return out, time.perf_counter() - t0


def compare_with_ipctk(y, mesh, resolution: float) -> None:
    params = dict(stage_defaults("yarn-relax"), history=False)
    X, dX, guard, _ = captured_step(y, mesh, 10, params)
    try:
        import ipctk  # noqa: F401
    except ImportError:
        print("ipctk is not installed (make bench installs the [bench] extra): comparison left out")
        return
    print(f"pull-through detection against ipctk {ipctk.__version__} TightInclusionCCD "
          f"(tolerance {IPCTK_TOLERANCE:g}; {POLY} straight edges per segment, {POLY ** 2} edge "
          f"pairs per segment pair), resolution {resolution:g} radii:")
    print(f"{'motion':>14} {'pairs':>6} {'ours/s':>10} {'ipctk/s':>9} {'ratio':>7} "
          f"{'ours hit':>8} {'ipctk hit':>9} {'missed':>6}")
    rng = np.random.default_rng(0)
    jolt = rng.normal(scale=RANDOM_MOTION / np.sqrt(3), size=dX.shape)
    for label, D in (("real step", dX), (f"{AMPLIFY:g}x the step", AMPLIFY * dX),
                     (f"random {RANDOM_MOTION:g} r", jolt)):
        pairs = pt.candidate_pairs(X, D, guard.controls, guard.seg_yarn, guard.seg_arc,
                                   guard.yarn_length, guard.closed, guard.exclusion,
                                   DIAMETER)
        ours_s, (hit, *_rest) = best_of(lambda: pt.test_pairs(X, D, guard.controls, pairs,
                                                               resolution), repeats=3)
        limit = min(len(pairs), IPCTK_MAX_PAIRS)
        theirs, ipctk_s = ipctk_pairs(X, D, guard.controls, pairs, limit)
        missed = np.flatnonzero(theirs & ~hit[:limit])
        ours_rate = len(pairs) / ours_s
        their_rate = limit / ipctk_s
        print(f"{label:>14} {len(pairs):>6} {ours_rate:>10.0f} {their_rate:>9.0f} "
              f"{ours_rate / their_rate:>6.0f}x {int(hit[:limit].sum()):>8} "
              f"{int(theirs.sum()):>9} {len(missed):>6}")
        for k in missed[:5]:
            print(f"    missed pair {pairs[k].tolist()}")


def safe_bounds_speedup(y, mesh, steps: int) -> None:
    """Relax ``steps`` steps with and without safe bounds: skipped share and detector time."""
    from stitchmesh.stages.yarn_relax.setup import make_shape

    X0 = y.point_position / float(np.median(y.point_radius))
    base = dict(stage_defaults("yarn-relax"), history=False, max_steps=steps, tolerance=1e-12)
    topo = ye.topology(y.yarn_offsets, y.yarn_closed, X0, base["rest_scale"])
    border = np.unique(mesh.edge_faces[mesh.edge_faces[:, 1] < 0, 0])
    c = kernel.Constraint(kernel.border_groups(y.point_loop, y.point_face, border)
                          if len(border) else [])
    shape = make_shape(y, mesh, X0, base)
    rows = {}
    for pairs, bounds in (("contact", True), ("contact", False), ("reach", True)):
        res = kernel.relax(X0, topo, dict(base, safe_bounds=bounds, pullthrough_pairs=pairs), c,
                           shape=shape)
        h = res.history
        rows[pairs, bounds] = (h["pullthrough_candidates"].sum(), h["pullthrough_skipped"].sum(),
                               h["pullthrough_sphere_tests"].sum(),
                               h["seconds_detection"][1:].mean(),
                               h["seconds_detection"][1:].sum() / max(h["wall_time"][-1], 1e-9))
    on, off, ours = rows["contact", True], rows["contact", False], rows["reach", True]
    print(f"safe bounds over {steps} steps of the {y.n_points}-point glove tube, the paper's broad phase "
          f"(every pair in contact): {100 * on[1] / max(on[0], 1):.1f} % of {on[0] // steps} "
          f"candidate pairs per step skipped; sphere tests {on[2]:.0f} vs {off[2]:.0f} without; "
          f"detection {1e3 * on[3]:.1f} ms vs {1e3 * off[3]:.1f} ms per step "
          f"({off[3] / on[3]:.1f}x faster; {100 * on[4]:.0f} % vs {100 * off[4]:.0f} % of the "
          f"step)")
    print(f"our broad phase (pairs whose centre lines could meet within the step's motion): "
          f"{ours[0] / steps:.0f} candidate pairs per step, {ours[2]:.0f} sphere tests, "
          f"detection {1e3 * ours[3]:.1f} ms per step ({100 * ours[4]:.0f} % of the step)")


def report() -> None:
    from yarn_relax_bench import made_into_yarn

    y, mesh = made_into_yarn("sheet", dict(width=0.05, height=0.032, columns=2, rows=2),
                             "braid-cable")
    compare_with_ipctk(y, mesh, stage_defaults("yarn-relax")["pullthrough_resolution"])
    from yarn_relax_speed_bench import MODELS

    y, mesh = made_into_yarn(*MODELS["glove"][:3])        # garment-sized: the glove tube
    safe_bounds_speedup(y, mesh, 20)


if __name__ == "__main__":
    report()
