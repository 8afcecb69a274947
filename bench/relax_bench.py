"""mesh-relax benchmarks: speed on a sweater-sized stitch mesh against a memory-bandwidth floor
measured in the same run, and error against run time (residual and distance to a tightly
converged reference, per solver setting), plotted to a PNG."""

from __future__ import annotations

import os
import time

import numpy as np

from stitchmesh.registry import stage_defaults
from stitchmesh.numerics import generators
from stitchmesh.stages.label.kernel import label_mesh
from stitchmesh.stages.mesh_relax import kernel as relax_kernel
from stitchmesh.stages.tessellate.kernel import tessellate

SETTINGS = [(step, cg) for step in (1.0, 3.0, 10.0, 30.0) for cg in (0.5, 0.1, 0.01)]


def sweater():
    v, o, c = generators.tapered_tube(0.2, 0.18, 0.6, 32, 12)
    lm = label_mesh(v, o, c, stage_defaults("label")).mesh
    res = tessellate(lm, (0.006, 0.005), stage_defaults("tessellate"))
    return res.mesh, res.input_mesh


def bandwidth_gbs(n_bytes: int = 1 << 27) -> float:
    """Streaming bandwidth a + b -> c on one core, best of 5 (GB/s, counting 3 arrays)."""
    a = np.ones(n_bytes // 8)
    b = np.ones_like(a)
    c = np.empty_like(a)
    best = float("inf")
    for _ in range(5):
        t = time.perf_counter()
        np.add(a, b, out=c)
        best = min(best, time.perf_counter() - t)
    return 3 * a.nbytes / best / 1e9


def bytes_per_iteration(sm) -> int:
    """Data one conjugate-gradient iteration must stream at least once: every element array the
    product reads (indices and Hessian data) plus six (V, 3) float64 vectors."""
    from stitchmesh.stages.mesh_relax.elements import build_elements

    el = build_elements(sm)
    s, w, h = len(el.springs), len(el.struts), len(el.shear)
    per = s * (16 + 24 + 16) + w * (24 + 24 + 16) + h * (24 + 72)
    return per + 6 * sm.n_vertices * 24


def speed(sm, im) -> dict:
    relax_kernel.relax(sm, im, dict(stage_defaults("mesh-relax"), max_steps=2))      # compile
    t = time.perf_counter()
    res = relax_kernel.relax(sm, im, stage_defaults("mesh-relax"))
    total = time.perf_counter() - t
    h = res.history
    n = len(h["step"])
    gbs = bandwidth_gbs()
    floor = bytes_per_iteration(sm) * h["cg_iterations"].mean() / (gbs * 1e9)
    per_step = h["wall_time"][-1] / n
    return {"faces": sm.n_faces, "vertices": sm.n_vertices, "seconds": total, "setup": res.setup_seconds,
            "steps": n, "per_step": per_step, "cg": h["cg_iterations"].mean(), "bandwidth": gbs,
            "floor": floor, "ratio": per_step / floor, "converged": res.converged,
            "reason": res.stop_reason}


def error_vs_time(sm, im, folder: str) -> tuple[str, list]:
    """Distance to the reference is measured on the shape: the RMS difference of all edge
    lengths, in stitch sizes. (A tube may turn about its axis at no cost; positions differ by
    that turning, the shape does not.)"""
    ref = relax_kernel.relax(sm, im, dict(stage_defaults("mesh-relax"), step=1000.0, cg_tolerance=1e-6,
                                          cg_max_iterations=3000, tolerance=1e-7, max_steps=80))
    x_ref = ref.positions / ref.rest[0]
    e = sm.edges
    l_ref = np.linalg.norm(x_ref[e[:, 1]] - x_ref[e[:, 0]], axis=1)
    curves = []
    for step, cg in SETTINGS:
        dist = []

        def on_step(_, record, X):
            lengths = np.linalg.norm(X[e[:, 1]] - X[e[:, 0]], axis=1)
            dist.append(float(np.sqrt(np.mean((lengths - l_ref) ** 2))))

        res = relax_kernel.relax(sm, im, dict(stage_defaults("mesh-relax"), step=step, cg_tolerance=cg,
                                              tolerance=1e-6, max_steps=120), on_step=on_step)
        curves.append({"step": step, "cg": cg, "time": res.history["wall_time"],
                       "residual": res.history["residual"], "distance": np.array(dist),
                       "converged": res.converged})
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    for c in curves:
        label = f"h={c['step']:g}, cg tol={c['cg']:g}"
        axes[0].semilogy(c["time"], c["residual"], label=label)
        axes[1].semilogy(c["time"], np.maximum(c["distance"], 1e-12), label=label)
    axes[0].set(xlabel="wall-clock time (s)", ylabel="RMS filtered force",
                title="residual against run time")
    axes[1].set(xlabel="wall-clock time (s)",
                ylabel="RMS edge-length difference to reference (stitch sizes)",
                title="error against run time")
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    axes[1].legend(fontsize=7, ncol=2)
    fig.suptitle(f"mesh-relax on a {sm.n_faces}-face stitch mesh; reference: h = 1000, CG 1e-6, "
                 f"{len(ref.history['step'])} steps, {ref.stop_reason.split(':')[0]}", fontsize=9)
    os.makedirs(folder, exist_ok=True)
    path = os.path.join(folder, "mesh-relax-error-vs-time.png")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path, curves


def per_step_ms(sm, im, threads: int) -> float:
    import numba

    numba.set_num_threads(threads)
    res = relax_kernel.relax(sm, im, dict(stage_defaults("mesh-relax"), max_steps=13))
    return 1e3 * res.history["wall_time"][-1] / len(res.history["step"])


def under_load(sm, im) -> dict:
    """ms per step quiet with every core, and beside one busy process: with every core (as a
    fixed thread count would) and with the thread count the stage picks (numerics/threads)."""
    import subprocess
    import sys

    import numba

    from stitchmesh.numerics.threads import free_cores

    cores = numba.config.NUMBA_NUM_THREADS
    quiet = min(per_step_ms(sm, im, cores) for _ in range(2))
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.5)
        picked = min(free_cores(), cores)
        fixed = min(per_step_ms(sm, im, cores) for _ in range(2))
        chosen = min(per_step_ms(sm, im, picked) for _ in range(2))
    finally:
        busy.kill()
        busy.wait()
        numba.set_num_threads(cores)
    return {"cores": cores, "quiet": quiet, "fixed": fixed, "picked": picked, "chosen": chosen}


def report(folder: str) -> None:
    sm, im = sweater()
    s = speed(sm, im)
    print("mesh-relax on the sweater body (defaults; per step = wall time of the steps / steps)")
    print(f"  faces {s['faces']}, vertices {s['vertices']}: {s['seconds']:.2f} s in all "
          f"(setup {s['setup']:.2f} s), {s['steps']} steps, {1e3 * s['per_step']:.1f} ms per step, "
          f"{s['cg']:.1f} CG iterations per step")
    print(f"  memory-bandwidth floor: {s['bandwidth']:.1f} GB/s measured, "
          f"{1e3 * s['floor']:.1f} ms per step to stream the step's data once per CG iteration; "
          f"time per step / floor = {s['ratio']:.1f}")
    print(f"  targets: to tolerance under 3 s: {'yes' if s['seconds'] < 3 else 'NO'}; "
          f"under 50 ms per step: {'yes' if s['per_step'] < 0.05 else 'NO'}  ({s['reason']})")
    load = under_load(sm, im)
    print(f"  beside one busy process (a core kept busy): {load['fixed']:.1f} ms per step "
          f"with {load['cores']} threads (a fixed count), {load['chosen']:.1f} ms with "
          f"{load['picked']} picked from the free cores; quiet with {load['cores']}: "
          f"{load['quiet']:.1f} ms; fixed / picked = {load['fixed'] / load['chosen']:.1f}")
    path, curves = error_vs_time(sm, im, folder)
    print(f"error against run time, per setting (plot: {path}); seconds until the RMS edge-length "
          "difference to the reference falls below 1e-2, 1e-3 and 1e-4 stitch sizes")
    print(f"  {'step':>5} {'cg tol':>7} {'steps':>5} {'t(1e-2)':>8} {'t(1e-3)':>8} {'t(1e-4)':>8} "
          f"{'final':>9}")
    for c in curves:
        def reach(eps):
            hit = np.flatnonzero(c["distance"] < eps)
            return f"{c['time'][hit[0]]:.2f}" if hit.size else "-"
        print(f"  {c['step']:>5g} {c['cg']:>7g} {len(c['time']):>5} {reach(1e-2):>8} {reach(1e-3):>8} "
              f"{reach(1e-4):>8} {c['distance'][-1]:>9.2e}")
