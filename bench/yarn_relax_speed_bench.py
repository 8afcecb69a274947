"""yarn-relax at garment size (issue 13's targets, on one of these 2-core machines):

- glove-sized (a tube of about 89,000 control points; the paper's glove has 88,196): under
  0.5 s per step, relaxed to the stopping threshold in under 5 minutes;
- sweater-sized (a tapered tube of 590,400 control points; the paper's sweater has 407,746):
  under 2 s per step in under 8 GiB.

Both run to convergence with the default solver (the per-step figure is the whole run's
mean); the sweater with the implicit solver is timed over its first 8 steps only.

Each model runs with each solver (the default first) in its own process (its peak resident
memory is that process's). Printed: seconds per step and its breakdown (contact search,
assembly, solve, pull-through detection, line search), CG iterations (implicit) or L-BFGS
pairs held (lbfgs), steps to convergence (or the cap), peak memory, and the ratio of the time
per step to a memory-bandwidth floor measured in the same run: the bytes one step must stream
at least over the machine's streaming bandwidth (numpy triad). Implicit: every CG iteration
reads the along-yarn matrix, the contact pair matrix and a dozen vectors once. L-BFGS: the
along-yarn band written, factored (read and written) and read by two solves (read twice
each), the contact pair list read once, and the two-loop recursion's 4 vectors per pair plus
a dozen more.
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
MODELS = {
    # name: (generator, parameters, pattern, max steps, wall-clock cap in s)
    "glove": ("tube", dict(radius=0.3 / (2 * np.pi), height=0.36, segments=12, rings=12), None,
              400, 300.0),
    "sweater": ("tapered_tube", dict(radius_bottom=0.2, radius_top=0.18, height=0.6,
                                     segments=40, rings=14), None, 300, 600.0),
}
TARGETS = {"glove": (0.5, 300.0), "sweater": (2.0, None)}
SOLVERS = ("lbfgs", "implicit")       # the default first
SHORT = {("sweater", "implicit"): 8}   # runs only timed over their first steps


def triad_bandwidth(n: int = 20_000_000) -> float:
    """Bytes per second of a = b + s c over n float64 (best of 3; 3 arrays streamed)."""
    b = np.random.rand(n)
    c = np.random.rand(n)
    a = np.empty(n)
    best = np.inf
    for _ in range(3):
        t = time.perf_counter()
        np.multiply(c, 1.5, out=a)
        np.add(a, b, out=a)
        best = min(best, time.perf_counter() - t)
    return 4 * 8 * n / best          # multiply: read c, write a; add: read a, b, write a


def run_model(name: str, solver: str) -> dict:
    """Relax one model in this process; return its figures."""
    sys.path.insert(0, HERE)
    from yarn_relax_bench import made_into_yarn

    from stitchmesh.numerics import yarn_energy as ye
    from stitchmesh.numerics.threads import use_free_cores
    from stitchmesh.registry import stage_defaults
    from stitchmesh.stages.yarn_relax import kernel
    from stitchmesh.stages.yarn_relax.setup import make_shape

    generator, kw, pattern, max_steps, cap = MODELS[name]
    max_steps = SHORT.get((name, solver), max_steps)
    threads = use_free_cores()
    t0 = time.perf_counter()
    y, mesh = made_into_yarn(generator, kw, pattern)
    params = dict(stage_defaults("yarn-relax"), history=False, max_steps=max_steps,
                  solver=solver)
    X0 = y.point_position / float(np.median(y.point_radius))
    topo = ye.topology(y.yarn_offsets, y.yarn_closed, X0, params["rest_scale"])
    border = np.unique(mesh.edge_faces[mesh.edge_faces[:, 1] < 0, 0])
    c = kernel.Constraint(kernel.border_groups(y.point_loop, y.point_face, border)
                          if len(border) else [])
    shape = make_shape(y, mesh, X0, params)
    setup = time.perf_counter() - t0
    started = time.perf_counter()

    class Stop(Exception):
        pass

    def on_step(step, record, X):
        if time.perf_counter() - started > cap:
            raise Stop

    # the implicit step's matrix, for its bandwidth floor (built before the run: not in it)
    nnz = (ye.AlongYarnHessian(topo, params["k_bend"]).matrix(
        X0, params["k_stretch"], np.ones(3 * len(X0))).nnz if solver == "implicit" else 0)
    try:
        res = kernel.relax(X0, topo, params, c, on_step=on_step, shape=shape)
        h, steps, converged = res.history, res.steps, res.converged
    except Stop:
        h, steps, converged = None, None, False
    if h is None:                      # the cap: rerun the figures from a short run
        res = kernel.relax(X0, topo, dict(params, max_steps=5), c, shape=shape)
        h = res.history
        steps = None
    wall = np.diff(np.r_[0.0, h["wall_time"]])[1:] if len(h["wall_time"]) > 1 else h["wall_time"]
    parts = {k: float(h[k][1:].mean() if len(h[k]) > 1 else h[k].mean())
             for k in ("seconds_contacts", "seconds_assembly", "seconds_solve",
                       "seconds_detection", "seconds_line_search")}
    cg = float(h["cg_iterations"].mean())
    contacts = float(h["contacts"].mean())
    # the bytes a CG iteration streams at least: the along-yarn matrix (8-byte values, 4-byte
    # indices), the contact pair matrix twice (G and G^T: 8 entries per pair), 12 vectors
    vector = 3 * len(X0) * 8
    if solver == "lbfgs":
        band = 9 * 3 * len(X0) * 8
        bytes_per_step = (7 * band + 16 * contacts
                          + (4 * params["lbfgs_memory"] + 12) * vector)
    else:
        bytes_per_step = (nnz * 12 + 2 * 8 * contacts * 12 + 12 * vector) * cg
    return {"name": name, "solver": solver, "points": int(y.n_points), "faces": int(mesh.n_faces),
            "threads": threads, "setup": setup, "per_step": float(wall.mean()),
            "parts": parts, "cg": cg, "contacts": contacts, "steps": steps,
            "converged": bool(converged), "wall": float(h["wall_time"][-1]),
            "bytes_per_step": bytes_per_step,
            "peak_rss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}


def report() -> None:
    bandwidth = triad_bandwidth()
    print(f"yarn-relax at garment size; streaming bandwidth {bandwidth / 1e9:.1f} GB/s (numpy "
          f"triad)")
    for name, solver in ((n, v) for n in MODELS for v in SOLVERS):
        out = subprocess.run([sys.executable, os.path.abspath(__file__), name, solver],
                             capture_output=True, text=True)
        if out.returncode != 0:
            print(f"{name} ({solver}): failed\n{out.stderr[-2000:]}")
            continue
        r = json.loads(out.stdout.strip().splitlines()[-1])
        floor = r["bytes_per_step"] / bandwidth
        target_step, target_total = TARGETS[name]
        parts = ", ".join(f"{k.replace('seconds_', '')} {v:.2f}" for k, v in r["parts"].items())
        if r["converged"]:
            done = f"converged in {r['steps']} steps, {r['wall']:.0f} s"
        elif (name, solver) in SHORT:
            done = f"timed over its first {SHORT[name, solver]} steps only"
        else:
            done = f"not converged within {MODELS[name][3]} steps or {MODELS[name][4]:.0f} s"
        print(f"{name}, solver {solver}: {r['points']} control points ({r['faces']} faces), {r['threads']} "
              f"threads; {r['per_step']:.2f} s per step (target {target_step} s: "
              f"{'met' if r['per_step'] <= target_step else 'missed'}): {parts}; "
              f"{r['cg']:.0f} {'L-BFGS pairs' if solver == 'lbfgs' else 'CG iterations'}, "
              f"{r['contacts']:.0f} contact pairs per step; {done}"
              + (f" (target {target_total:.0f} s)" if target_total else "")
              + f"; peak memory {r['peak_rss'] / 2 ** 30:.2f} GiB; bandwidth floor "
              f"{floor:.3f} s per step, ratio {r['per_step'] / floor:.0f}x; setup {r['setup']:.1f} s")
        sys.stdout.flush()


if __name__ == "__main__":
    if len(sys.argv) > 1:
        print(json.dumps(run_model(sys.argv[1], sys.argv[2])))
    else:
        report()
