"""yarn-relax benchmarks: error against run time on a small stockinette swatch (the residual
and the RMS distance to a tightly converged reference, in yarn radii, against wall-clock time,
one curve per setting of step, CG tolerance, tau and preconditioner), as a table and a PNG; and
the relaxed stockinette's stitch width-to-height ratio beside the relaxed periodic tile of
../shared/data/madypg-yarn-patterns (Sperl et al. 2021)."""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from stitchmesh.numerics import yarn_energy as ye
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.yarn_relax.cli import make_shape
from stitchmesh.swatches import yarn_swatch
from stitchmesh.stages.yarn_relax.kernel import Constraint, border_groups, loop_faces, relax

TILE = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "madypg-yarn-patterns",
                    "pyp", "model_stock_9.pyp")
DEFAULT = dict(step=30.0, damping=1.0, cg_tolerance=1e-1, tau=0.25, preconditioner="yarn")
SETTINGS = [DEFAULT] + [dict(DEFAULT, **change) for change in (
    dict(step=10.0), dict(step=100.0), dict(cg_tolerance=1e-2), dict(tau=0.1),
    dict(preconditioner="jacobi"), dict(preconditioner="jacobi", cg_tolerance=1e-2),
    dict(preconditioner="none"), dict(step=100.0, damping=0.1),
    dict(step=1000.0, damping=0.01))]
# the reference: lightly damped, tight CG, long (lowest energy of the settings tried)
REFERENCE = dict(DEFAULT, step=100.0, damping=0.1, cg_tolerance=1e-3, tolerance=1e-9,
                 max_steps=600)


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


def run(y, mesh, params, reference=None):
    X0, topo, c, shape = setup(y, mesh, params)
    trace = []
    t0 = time.perf_counter()

    def on_step(step, record, X):
        dist = (float(np.sqrt(np.mean(np.sum((X - reference) ** 2, axis=1))))
                if reference is not None else np.nan)
        trace.append((time.perf_counter() - t0, record["residual"], dist))

    res = relax(X0, topo, params, c, on_step=on_step, shape=shape)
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


def error_table(label: str, y, mesh, settings: list, png: str) -> dict:
    """Relax with each setting; print residual and distance to the reference against time;
    plot them. Returns {index of the setting: its result}."""
    base = dict(stage_defaults("yarn-relax"), history=False)
    print(f"yarn-relax error against run time: {label} ({mesh.n_faces} faces, {y.n_points} "
          f"control points); reference: {REFERENCE}")
    ref, _ = run(y, mesh, dict(base, **REFERENCE))
    print(f"reference: {ref.steps} steps, RMS motion of its last step "
          f"{ref.history['rms_motion'][-1]:.2e} radii, energy {ref.history['energy'][-1]:.4f}")
    print(f"{'step':>6} {'alpha':>6} {'CG tol':>7} {'tau':>5} {'precond':>8} {'steps':>6} "
          f"{'seconds':>8} {'CG/step':>7} {'energy':>8} {'dist end':>9} {'t(d<5)':>7} "
          f"{'t(d<4.5)':>9}  stop")
    curves, results = [], {}
    for k, s in enumerate(settings):
        res, trace = run(y, mesh, dict(base, **s), ref.X)
        curves.append((s, trace))
        results[k] = res

        def first(limit):
            hit = np.flatnonzero(trace[:, 2] < limit)
            return f"{trace[hit[0], 0]:.2f}" if len(hit) else "-"

        print(f"{s['step']:>6g} {s['damping']:>6g} {s['cg_tolerance']:>7g} {s['tau']:>5g} "
              f"{s['preconditioner']:>8} {res.steps:>6} {trace[-1, 0]:>8.2f} "
              f"{res.history['cg_iterations'].mean():>7.1f} {res.history['energy'][-1]:>8.3f} "
              f"{trace[-1, 2]:>9.3f} {first(5.0):>7} {first(4.5):>9}  "
              f"{'converged' if res.converged else 'cap'}")
        sys.stdout.flush()
    _plot(curves, png)
    print(f"wrote {png}")
    return results


def report(folder: str) -> None:
    base = dict(stage_defaults("yarn-relax"), history=False)
    y, mesh, _ = swatch()
    results = error_table("a stockinette swatch", y, mesh, SETTINGS,
                          os.path.join(folder, "yarn-relax-error-vs-time.png"))
    ours = stitch_ratio(y, mesh, results[0].X)
    generated = stitch_ratio(y, mesh, y.point_position / float(np.median(y.point_radius)))
    free, _ = run(y, mesh, dict(base, patches=False, border_constraint=False, max_steps=300))
    loose = stitch_ratio(y, mesh, free.X)
    tile = tile_ratio()
    for label, value in (("shape-preserving (defaults)", ours),
                         (f"free: no Eq. 5, no patches ({free.steps} steps)", loose)):
        print(f"stockinette stitch width / height, {label}: {value:.3f} (generated "
              f"{generated:.3f}); " + (f"relaxed tile of madypg-yarn-patterns {tile:.3f}: "
                                       f"difference {100 * (value - tile) / tile:+.1f} %"
                                       if tile else "(shared tile absent)"))
    print()
    y, mesh = made_into_yarn("sheet", dict(width=0.05, height=0.032, columns=2, rows=2),
                             "braid-cable")
    error_table("the braid cable swatch", y, mesh,
                [DEFAULT, dict(DEFAULT, cg_tolerance=1e-2),
                 dict(DEFAULT, preconditioner="jacobi"),
                 dict(DEFAULT, preconditioner="jacobi", cg_tolerance=1e-2)],
                os.path.join(folder, "yarn-relax-error-vs-time-braid.png"))


def _plot(curves, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig, axes = plt.subplots(1, 2, figsize=(12, 5))
    colours = plt.cm.tab10.colors
    for k, (s, trace) in enumerate(curves):
        label = (f"h={s['step']:g} alpha={s['damping']:g} cg={s['cg_tolerance']:g} "
                 f"tau={s['tau']:g} {s['preconditioner']}")
        style = {"jacobi": "-", "yarn": "--"}.get(s["preconditioner"], ":")
        axes[0].loglog(trace[:, 0], trace[:, 2], style, color=colours[k % 10], label=label)
        axes[1].loglog(trace[:, 0], trace[:, 1], style, color=colours[k % 10], label=label)
    axes[0].set_xlabel("wall-clock time (s)")
    axes[0].set_ylabel("RMS distance to the reference (yarn radii)")
    axes[1].set_xlabel("wall-clock time (s)")
    axes[1].set_ylabel("residual (RMS constrained force)")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    report(os.path.join("build", "bench"))
