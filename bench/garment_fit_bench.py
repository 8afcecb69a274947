"""Garment fit bench (issue 28 item 4): do a garment's relaxed yarns keep its shape, and do its
2x2 rib's knit wales come together?

Builds a scene's stage files the way make does (``make build/<scene>/yarn-relax.h5`` from the
repository root; nothing is rebuilt that is up to date), then measures with
stitchmesh.garment_fit: the exact distance of the generated (yarn-gen.h5) and relaxed
(yarn-relax.h5) yarns, control points and curve samples (4 a segment), to the mesh-relax.h5
stitch-mesh surface, in yarn diameters (median, 95th percentile, max, fraction over 1 d), the
per-point change relaxed minus generated, the control points by their face's stitch type, and
in 2x2 rib faces (K2 P2 along a row) the median loop-centroid distance of knit-knit and
knit-purl neighbours, of the knit wales either side of the two purl wales, and of one whole
repeat, generated and relaxed, with the relaxed / generated ratios (< 1: closer together).

Target: relaxed curve samples within 1 d of the surface (the fraction over 1 d reported, and
the generated yarns' own fraction beside it: yarn-gen offsets yarn about +-2 radii off the
surface by the stitch model).

Writes build/bench/garment_fit.json (one entry per scene measured, kept across runs) and
garment_fit.md (the table of every entry).

examples:
  .venv/bin/python bench/garment_fit_bench.py                   # the default tube
  .venv/bin/python bench/garment_fit_bench.py --scene sweater   # slow: minutes of yarn-relax
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
sys.path.insert(0, ROOT)


def build(scene: str, build_dir: str) -> float:
    """Make the scene's yarn-relax.h5 (and what it needs) under ``build_dir``; seconds taken."""
    t = time.perf_counter()
    target = os.path.join(build_dir, scene, "yarn-relax.h5")
    subprocess.run(["make", "--no-print-directory", f"BUILD={build_dir}", target], cwd=ROOT,
                   check=True)
    return time.perf_counter() - t


def relax_settings(path: str) -> dict:
    """The yarn-relax parameters that decide whether the garment is held (Eq. 5, patches, free)
    and how it stopped, from the relaxed file's recorded stage parameters."""
    from stitchmesh.formats.hdf5 import read_stage_file

    sf = read_stage_file(path)
    p = sf.stage_parameters
    keys = ("border_constraint", "patches", "free", "solver", "max_steps", "tolerance",
            "steps", "converged", "stop_reason")
    return {k: p[k] for k in keys if k in p}


def measure(scene: str, build_dir: str) -> dict:
    from stitchmesh.garment_fit import garment_fit

    folder = os.path.join(build_dir, scene)
    t = time.perf_counter()
    out = garment_fit(*(os.path.join(folder, f) for f in
                        ("mesh-relax.h5", "yarn-gen.h5", "yarn-relax.h5")))
    out["measure_seconds"] = time.perf_counter() - t
    out["yarn_relax"] = relax_settings(os.path.join(folder, "yarn-relax.h5"))
    return out


def _row(label: str, s: dict) -> str:
    return (f"| {label} | {s['points']} | {s['median']:.3f} | {s['p95']:.3f} | {s['max']:.3f} | "
            f"{100 * s['over_1d']:.2f} % |")


def table(results: dict) -> str:
    """Markdown tables of every scene's figures."""
    from stitchmesh.garment_fit import PAIRS

    lines = ["# Garment fit (issue 28 item 4)", "",
             "Distance of the yarns to the mesh-relax stitch-mesh surface, in yarn diameters d "
             "(exact point-triangle distance to the fan-triangulated faces).", ""]
    for scene, r in results.items():
        lines += [f"## {scene}", "",
                  f"d = {r['diameter_mm']:.4f} mm; yarn-relax: "
                  + ", ".join(f"{k} = {v}" for k, v in r["yarn_relax"].items()), "",
                  "| yarns | points | median (d) | 95th pct (d) | max (d) | over 1 d |",
                  "|---|---:|---:|---:|---:|---:|"]
        for state in ("generated", "relaxed"):
            for kind in ("control_points", "curve_samples"):
                lines.append(_row(f"{state}, {kind.replace('_', ' ')}", r[state][kind]))
        if "change" in r:
            c = r["change"]
            lines += ["", f"relaxed minus generated, per control point (d): median "
                      f"{c['median']:+.3f}, 95th pct {c['p95']:+.3f}, min {c['min']:+.3f}, "
                      f"max {c['max']:+.3f}; farther by over 1 d: "
                      f"{100 * c['farther_by_1d']:.2f} %"]
        bt = r["by_stitch_type"]
        lines += ["", "control points by the stitch type of their face (d; median, over 1 d):", "",
                  "| stitch type | points | generated median | generated over 1 d | "
                  "relaxed median | relaxed over 1 d |", "|---|---:|---:|---:|---:|---:|"]
        for t, gs in bt["generated"].items():
            rs = bt["relaxed"].get(t)
            if rs is None:
                continue
            lines.append(f"| {t} | {gs['points']} | {gs['median']:.3f} | "
                         f"{100 * gs['over_1d']:.2f} % | {rs['median']:.3f} | "
                         f"{100 * rs['over_1d']:.2f} % |")
        rib = r["rib"]
        g, x = rib["generated"], rib["relaxed"]
        lines += ["", "2x2 rib loop-centroid spacing (mm), median over pairs:", "",
                  "| pair | pairs | generated | relaxed | relaxed / generated |",
                  "|---|---:|---:|---:|---:|",
                  *(f"| {k.replace('_', ' ')} | {g[k + '_pairs']} | {g[k]:.3f} | {x[k]:.3f} | "
                    f"{rib[k + '_ratio']:.4f} |" for k in PAIRS), ""]
    return "\n".join(lines)


def report(out: str, scene: str = "tube", build_dir: str = "build", make: bool = True) -> dict:
    """Build (unless ``make`` is false) and measure ``scene``; print its table; merge it into
    ``out``/garment_fit.json and rewrite garment_fit.md."""
    seconds = build(scene, build_dir) if make else 0.0
    r = measure(scene, build_dir)
    r["build_seconds"] = seconds
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, "garment_fit.json")
    results = {}
    if os.path.exists(path):
        with open(path) as fh:
            results = json.load(fh)
    results[scene] = r
    with open(path, "w") as fh:
        json.dump(results, fh, indent=2, sort_keys=True)
    with open(os.path.join(out, "garment_fit.md"), "w") as fh:
        fh.write(table(results))
    print(table({scene: r}))
    print(f"(build {seconds:.1f} s, measure {r['measure_seconds']:.1f} s; wrote {path})")
    return r


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="tube", help="a scene of pipeline.toml (default: tube)")
    ap.add_argument("--build", default="build", help="the build folder (default: build)")
    ap.add_argument("--out", default=os.path.join("build", "bench"))
    ap.add_argument("--no-make", action="store_true", help="measure the files already built")
    a = ap.parse_args(argv)
    report(a.out, a.scene, a.build, make=not a.no_make)
    return 0


if __name__ == "__main__":
    sys.exit(main())
