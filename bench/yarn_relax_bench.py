"""yarn-relax benchmarks: error against run time on a small stockinette swatch (the residual
and the RMS distance to a tightly converged reference, in yarn radii, against wall-clock time,
one curve per setting of step, CG tolerance, tau and preconditioner), as a table and a PNG; the
same for a free relaxation (no Eq. 5, no patches: Newton, L-BFGS and the implicit step against
a long Newton run; `--free` runs only that); and
the relaxed stockinette's stitch width-to-height ratio beside the relaxed periodic tile of
../shared/data/madypg-yarn-patterns (Sperl et al. 2021)."""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from stitchmesh.numerics import yarn_contact as yc
from stitchmesh.numerics import yarn_energy as ye
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.yarn_relax.setup import make_shape
from swatches import yarn_swatch  # bench/swatches.py (a script's folder is on the path)
from stitchmesh.stages.yarn_relax.kernel import (Constraint, RelaxResult, border_groups,
                                                  loop_faces, relax)

TILE = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "madypg-yarn-patterns",
                    "pyp", "model_stock_9.pyp")
# the stage's defaults, and the paper's implicit step as the defaults had it before L-BFGS
DEFAULT = dict(solver="lbfgs", lbfgs_memory=10, tolerance=3e-3, step=30.0, damping=1.0,
               cg_tolerance=1e-1, tau=0.25, preconditioner="yarn")
PAPER = dict(DEFAULT, solver="implicit", tolerance=1e-2)
SETTINGS = [DEFAULT] + [dict(DEFAULT, **change) for change in (
    dict(tolerance=1e-2), dict(lbfgs_memory=30), dict(preconditioner="jacobi"),
    dict(tau=0.1), dict(tau=0.5), dict(tolerance=1e-3, max_steps=5000),
    dict(tolerance=1e-3, max_steps=5000, lbfgs_memory=30))] + [PAPER] + [
    dict(PAPER, **change) for change in (
        dict(tolerance=3e-3), dict(step=10.0), dict(step=100.0), dict(cg_tolerance=1e-2),
        dict(tau=0.1), dict(preconditioner="jacobi"), dict(preconditioner="jacobi", cg_tolerance=1e-2),
        dict(preconditioner="none"), dict(step=100.0, damping=0.1),
        dict(step=1000.0, damping=0.01))]
BRAID_SETTINGS = [DEFAULT, dict(DEFAULT, tolerance=1e-2),
                  dict(DEFAULT, tolerance=1e-3, max_steps=5000),
                  dict(DEFAULT, tolerance=1e-3, max_steps=5000, lbfgs_memory=30), PAPER,
                  dict(PAPER, cg_tolerance=1e-2), dict(PAPER, preconditioner="jacobi")]
# the reference: a local minimum, reached by the stage's own L-BFGS steps (so bounded by tau
# and guarded against pull-through) until the RMS constrained force is under REFERENCE_FORCE
REFERENCE = dict(DEFAULT, solver="lbfgs", lbfgs_memory=30, tolerance=1e-12, patience=10 ** 6,
                 max_steps=40_000)
REFERENCE_FORCE = 1e-5
REFERENCE_MORE = 3000


def made_into_yarn(generator: str, kw: dict, pattern: str | None = None):
    """A built-in mesh tessellated (5 x 4 mm stitches), patterned and made into yarn:
    (yarns, stitch mesh)."""
    return yarn_swatch(generator, kw, pattern)


def swatch(columns: int = 2, rows: int = 2, size=(0.04, 0.032)):
    """A stockinette sheet made into yarn: (yarns, mesh, radius)."""
    y, mesh = yarn_swatch("sheet", dict(width=size[0], height=size[1], columns=columns,
                                         rows=rows))
    return y, mesh, float(np.median(y.point_radius))


def setup(y, mesh, params):
    X0 = y.point_position / float(np.median(y.point_radius))
    topo = ye.topology(y.yarn_offsets, y.yarn_closed, X0, params["rest_scale"])
    border = np.unique(mesh.edge_faces[mesh.edge_faces[:, 1] < 0, 0])
    c = Constraint(border_groups(y.point_loop, y.point_face, border)
                   if params["border_constraint"] else [])
    return X0, topo, c, make_shape(y, mesh, X0, params) if params["patches"] else None


class _Reached(Exception):
    pass


SHAPE_SPACING = 0.25     # radii between the dense curve samples of shape_distance


def shape_distance(X: np.ndarray, R: np.ndarray, dense) -> float:
    """RMS distance (radii) from dense samples of the curves at X (P, 3) to the nearest sample
    of the same yarn at R (P, 3), both ways: the yarns' shapes compared, blind to yarn
    sliding along itself (which moves control points but not the curves). dense: the
    CurveSamples at SHAPE_SPACING."""
    from scipy.spatial import cKDTree

    a, b = yc.sample_positions(X, dense), yc.sample_positions(R, dense)
    apart = 1e6 * dense.yarn[:, None].astype(np.float64)     # keeps each yarn to itself
    A, B = np.hstack([a, apart]), np.hstack([b, apart])
    d = np.r_[cKDTree(B).query(A)[0], cKDTree(A).query(B)[0]]
    return float(np.sqrt(np.mean(d ** 2)))


def run(y, mesh, params, reference=None, force: float | None = None, X_start=None):
    """Relax with ``params`` (from X_start, radii, if given): (result, trace (steps, 4):
    seconds, residual, RMS control-point distance and shape_distance to ``reference`` in
    radii; the seconds leave out the time spent measuring distances). ``force``: stop once
    the residual is under it (the result then says converged, with that reason)."""
    X0, topo, c, shape = setup(y, mesh, params)
    if X_start is not None:
        X0 = X_start
    dense = yc.curve_samples(topo, SHAPE_SPACING)
    trace = []
    t0 = time.perf_counter()
    measuring = [0.0]
    last = {}

    def on_step(step, record, X):
        t = time.perf_counter()
        if reference is not None:
            dist = float(np.sqrt(np.mean(np.sum((X - reference) ** 2, axis=1))))
            shape_d = shape_distance(X, reference, dense)
        else:
            dist = shape_d = np.nan
        trace.append((t - t0 - measuring[0], record["residual"], dist, shape_d))
        measuring[0] += time.perf_counter() - t
        last.update(X=X, step=step, record=record)
        if force is not None and record["residual"] < force:
            raise _Reached

    try:
        res = relax(X0, topo, params, c, on_step=on_step, shape=shape)
    except _Reached:
        tr = np.array(trace)
        res = RelaxResult(last["X"], last["step"], True,
                          f"RMS constrained force {tr[-1, 1]:.2e} < {force:g}",
                          {k: np.array([last["record"][k]])
                           for k in ("energy", "cg_iterations", "rms_motion")})
    return res, np.array(trace)


def stitch_ratio(y, mesh, X) -> float:
    """Stitch width / height of a flat stockinette: the spacing of interior loops' centres
    along a row over the spacing of rows (sheet: course along x, wale along y)."""
    home = loop_faces(y.point_loop, y.point_face)
    n_loops = len(home)
    centre = np.zeros((n_loops, 3))
    for k in range(3):
        centre[:, k] = np.bincount(y.point_loop, weights=X[:, k], minlength=n_loops)
    centre /= np.maximum(np.bincount(y.point_loop, minlength=n_loops), 1)[:, None]
    border = set(mesh.edge_faces[mesh.edge_faces[:, 1] < 0, 0].tolist())
    rows = mesh.face_row
    widths, heights = [], []
    by_row = {}
    for j, f in enumerate(home):
        if f >= 0 and f not in border and mesh.face_stitch_type[f] == mesh.stitch_type_names.index("k"):
            by_row.setdefault(int(rows[f]), []).append(centre[j])
    keys = sorted(by_row)
    for r in keys:
        xs = np.sort([c[0] for c in by_row[r]])
        widths += list(np.diff(xs))
    means = [np.mean([c[1] for c in by_row[r]]) for r in keys]
    heights = list(np.diff(means))
    return float(np.median(widths) / np.median(np.abs(heights)))


def tile_ratio() -> float | None:
    """The relaxed periodic stockinette tile: 2 wales across px (two maxima of y along its first
    yarn), 1 row along py."""
    if not os.path.exists(TILE):
        return None
    lines = open(TILE).read().splitlines()
    px, py = (float(v) for v in lines[1].split()[:2])
    return (px / 2) / py


def reference_state(y, mesh, base: dict, spread: bool = True) -> np.ndarray:
    """The tightly converged reference (radii): REFERENCE's L-BFGS steps until the RMS
    constrained force is under REFERENCE_FORCE, then REFERENCE_MORE steps more; the shape
    change over those is printed as the reference's own uncertainty, and (spread) the shape
    distance to the minimum the same run finds from a start nudged by 1e-9 radii."""
    params = dict(base, **REFERENCE)
    ref, trace = run(y, mesh, params, force=REFERENCE_FORCE)
    print(f"reference: {ref.steps} L-BFGS steps, {trace[-1, 0]:.0f} s, "
          f"{'reached' if ref.converged else 'NOT reached'}: {ref.stop_reason}; energy "
          f"{ref.history['energy'][-1]:.5f}")
    more, _ = run(y, mesh, dict(params, max_steps=REFERENCE_MORE), X_start=ref.X)
    _, topo, _, _ = setup(y, mesh, params)
    dense = yc.curve_samples(topo, SHAPE_SPACING)
    print(f"  {REFERENCE_MORE} steps more: energy {more.history['energy'][-1]:.5f}, RMS force "
          f"{more.history['residual'][-1]:.2e}, shape change {shape_distance(ref.X, more.X, dense):.3f} "
          f"radii (control points {np.sqrt(np.mean(np.sum((ref.X - more.X) ** 2, axis=1))):.3f})")
    if spread:
        # the same L-BFGS run from a start moved by 1e-9 radii: which of the many nearby minima
        # a run ends in is chaotic, so distances to the reference have this floor
        X0, _, _, _ = setup(y, mesh, params)
        nudge = 1e-9 * np.random.default_rng(0).normal(size=X0.shape)
        other, _ = run(y, mesh, params, force=REFERENCE_FORCE, X_start=X0 + nudge)
        print(f"  the same run from a start moved by 1e-9 radii: {other.steps} steps, energy "
              f"{other.history['energy'][-1]:.5f}, shape distance to the reference "
              f"{shape_distance(other.X, more.X, dense):.3f} radii (the floor of the distances "
              f"below: neighbouring minima)")
    return more.X


def error_table(label: str, y, mesh, settings: list, png: str) -> dict:
    """Relax with each setting; print residual and distances to the reference against time;
    plot them. Returns {index of the setting: its result}."""
    base = dict(stage_defaults("yarn-relax"), history=False)
    print(f"yarn-relax error against run time: {label} ({mesh.n_faces} faces, {y.n_points} "
          f"control points); reference: {REFERENCE}")
    reference = reference_state(y, mesh, base)
    print("CG/step: conjugate gradient iterations per step (solver implicit) or L-BFGS pairs "
          "held (lbfgs); shape: RMS distance of the curves to the reference's (radii, "
          "shape_distance), points: of the control points; t(s<x): seconds until the shape "
          "distance fell under x radii")
    print("step, alpha and CG tol only matter to the implicit solver (step also scales the "
          "preconditioner's mass term), m only to L-BFGS")
    print(f"{'solver':>8} {'m':>3} {'step':>6} {'alpha':>6} {'CG tol':>7} {'tau':>5} {'precond':>8} "
          f"{'tol':>6} {'steps':>6} {'seconds':>8} {'CG/step':>7} {'energy':>8} {'shape':>6} "
          f"{'points':>6} {'t(s<2)':>7} {'t(s<1)':>7} {'t(s<.5)':>7} {'t(s<.2)':>7}  stop")
    curves, results = [], {}
    for k, s in enumerate(settings):
        res, trace = run(y, mesh, dict(base, **s), reference)
        curves.append((s, trace))
        results[k] = res

        def first(limit):
            hit = np.flatnonzero(trace[:, 3] < limit)
            return f"{trace[hit[0], 0]:.2f}" if len(hit) else "-"

        memory = s.get("lbfgs_memory", base["lbfgs_memory"]) if s["solver"] == "lbfgs" else "-"
        print(f"{s['solver']:>8} {memory:>3} {s['step']:>6g} {s['damping']:>6g} {s['cg_tolerance']:>7g} "
              f"{s['tau']:>5g} {s['preconditioner']:>8} {s.get('tolerance', base['tolerance']):>6g} "
              f"{res.steps:>6} {trace[-1, 0]:>8.2f} "
              f"{res.history['cg_iterations'].mean():>7.1f} {res.history['energy'][-1]:>8.3f} "
              f"{trace[-1, 3]:>6.3f} {trace[-1, 2]:>6.2f} {first(2.0):>7} {first(1.0):>7} "
              f"{first(0.5):>7} {first(0.2):>7}  {'converged' if res.converged else 'cap'}")
        sys.stdout.flush()
    _plot(curves, png)
    print(f"wrote {png}")
    return results, reference


# free relaxation (issue 28): no Eq. 5, no patches; the Newton solver against the others
FREE = dict(DEFAULT, border_constraint=False, patches=False, tolerance=1e-12, patience=10 ** 6,
            max_steps=1500)
FREE_SETTINGS = [dict(FREE, solver="newton", tau=2.0), dict(FREE, solver="newton", tau=0.5),
                 dict(FREE, solver="lbfgs"), dict(FREE, solver="lbfgs", tau=1.0),
                 dict(FREE, solver="implicit", tolerance=1e-12)]
FREE_REFERENCE = dict(FREE, solver="newton", tau=2.0, max_steps=6000)


def free_error_table(folder: str, size: int = 6, steps: int | None = None,
                     reference_steps: int | None = None) -> dict:
    """Error against run time of free relaxations of a size x size stockinette swatch: shape
    distance to and RMS force against wall-clock time per solver, the reference being
    FREE_REFERENCE's Newton steps (printed: its final force, and how far its last 1,000 steps
    still moved the curves, the reference's own uncertainty). Returns {label: final figures}."""
    base = dict(stage_defaults("yarn-relax"), history=False)
    y, mesh, _ = swatch(1, 1, (0.005 * size, 0.004 * size))
    reference = dict(base, **FREE_REFERENCE)
    if reference_steps is not None:
        reference["max_steps"] = max(int(reference_steps), 1001)
    settings = [s if steps is None else dict(s, max_steps=int(steps)) for s in FREE_SETTINGS]
    before, first_trace = run(y, mesh, dict(reference, max_steps=reference["max_steps"] - 1000))
    ref, ref_trace = run(y, mesh, dict(reference, max_steps=1000), X_start=before.X)
    ref_trace[:, 0] += first_trace[-1, 0]
    _, topo, _, _ = setup(y, mesh, dict(base, **FREE))
    dense = yc.curve_samples(topo, SHAPE_SPACING)
    drift = shape_distance(before.X, ref.X, dense)
    print(f"free relaxation, {size} x {size} stockinette ({y.n_points} control points); "
          f"reference: {before.steps + ref.steps} Newton steps, {ref_trace[-1, 0]:.0f} s, RMS force "
          f"{ref.history['residual'][-1]:.2e}, energy {ref.history['energy'][-1]:.4f}; its last "
          f"1000 steps moved the curves by {drift:.3f} radii (its uncertainty)")
    print(f"{'solver':>8} {'tau':>5} {'steps':>6} {'seconds':>8} {'energy':>9} {'force':>9} "
          f"{'shape':>7} {'t(s<2)':>7} {'t(s<1)':>7} {'t(s<.5)':>7}")
    curves, out = [], {}
    for s in settings:
        res, trace = run(y, mesh, dict(base, **s), ref.X)
        curves.append((s, trace))

        def first(limit):
            hit = np.flatnonzero(trace[:, 3] < limit)
            return f"{trace[hit[0], 0]:.2f}" if len(hit) else "-"

        label = f"{s['solver']} tau={s['tau']:g}"
        out[label] = dict(steps=res.steps, seconds=float(trace[-1, 0]),
                          force=float(trace[-1, 1]), shape=float(trace[-1, 3]))
        print(f"{s['solver']:>8} {s['tau']:>5g} {res.steps:>6} {trace[-1, 0]:>8.2f} "
              f"{res.history['energy'][-1]:>9.4f} {trace[-1, 1]:>9.2e} {trace[-1, 3]:>7.3f} "
              f"{first(2.0):>7} {first(1.0):>7} {first(0.5):>7}")
        sys.stdout.flush()
    png = os.path.join(folder, "yarn-relax-free-error-vs-time.png")
    _plot(curves, png)
    print(f"wrote {png}")
    return out


def report(folder: str) -> None:
    base = dict(stage_defaults("yarn-relax"), history=False)
    y, mesh, _ = swatch()
    results, reference = error_table("a stockinette swatch", y, mesh, SETTINGS,
                                     os.path.join(folder, "yarn-relax-error-vs-time.png"))
    ours = stitch_ratio(y, mesh, results[0].X)
    at_rest = stitch_ratio(y, mesh, reference)
    generated = stitch_ratio(y, mesh, y.point_position / float(np.median(y.point_radius)))
    free, _ = run(y, mesh, dict(base, patches=False, border_constraint=False, max_steps=300))
    loose = stitch_ratio(y, mesh, free.X)
    tile = tile_ratio()
    for label, value in (("shape-preserving (defaults)", ours),
                         ("the tightly converged reference", at_rest),
                         (f"free: no Eq. 5, no patches ({free.steps} steps)", loose)):
        print(f"stockinette stitch width / height, {label}: {value:.3f} (generated "
              f"{generated:.3f}); " + (f"relaxed tile of madypg-yarn-patterns {tile:.3f}: "
                                       f"difference {100 * (value - tile) / tile:+.1f} %"
                                       if tile else "(shared tile absent)"))
    print()
    y, mesh = made_into_yarn("sheet", dict(width=0.05, height=0.032, columns=2, rows=2),
                             "braid-cable")
    error_table("the braid cable swatch", y, mesh, BRAID_SETTINGS,
                os.path.join(folder, "yarn-relax-error-vs-time-braid.png"))
    print()
    free_error_table(folder)


def _plot(curves, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    colours = plt.cm.tab20.colors
    for k, (s, trace) in enumerate(curves):
        if s["solver"] == "newton":
            label = f"Newton tau={s['tau']:g}"
        elif s["solver"] == "lbfgs":
            label = (f"L-BFGS m={s.get('lbfgs_memory', 10)} tau={s['tau']:g} "
                     f"tol={s.get('tolerance', 1e-2):g} {s['preconditioner']}")
        else:
            label = (f"h={s['step']:g} alpha={s['damping']:g} cg={s['cg_tolerance']:g} "
                     f"tau={s['tau']:g} {s['preconditioner']}")
        style = ("-." if s["solver"] == "lbfgs" else "-" if s["solver"] == "newton"
                 else {"jacobi": "-", "yarn": "--"}.get(s["preconditioner"], ":"))
        width = 2.5 if s["solver"] == "newton" else 1.0
        axes[0].loglog(trace[:, 0], trace[:, 3], style, color=colours[k % 20], label=label,
                       linewidth=width)
        axes[1].loglog(trace[:, 0], trace[:, 1], style, color=colours[k % 20], label=label,
                       linewidth=width)
    axes[0].set_xlabel("wall-clock time (s)")
    axes[0].set_ylabel("shape distance to the reference (yarn radii)")
    axes[1].set_xlabel("wall-clock time (s)")
    axes[1].set_ylabel("residual (RMS constrained force)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--free", action="store_true", help="only the free relaxation's table")
    parser.add_argument("--steps", type=int, help="steps per free setting (default 1500)")
    parser.add_argument("--reference-steps", type=int, help="the free reference's Newton "
                        "steps (default 6000)")
    args = parser.parse_args()
    if args.free:
        free_error_table(os.path.join("build", "bench"), steps=args.steps,
                         reference_steps=args.reference_steps)
    else:
        report(os.path.join("build", "bench"))
