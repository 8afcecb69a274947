"""python -m stitchmesh.checks build/<scene>: the yarn checks of a built scene (see
stitchmesh.checks). Writes ``checks.json`` beside the stage files when every check passes;
when one fails, ``checks-failed.json`` with the same figures, a message naming the file and
what failed, and exit 1."""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from stitchmesh.formats.atomic import write_text
from stitchmesh.catalog import read_checked
from stitchmesh import cli
from stitchmesh.checks import yarns as yc
from stitchmesh.checks.crossings import chords, sign_flips
from stitchmesh.errors import CheckFailed, SchemaError

PROG = "stitchmesh-checks"


def _arrays(path: str):
    y = read_checked(path, expect=("yarn-model",)).yarns
    return (np.asarray(y.point_position, np.float64), np.asarray(y.yarn_offsets, np.int64),
            np.asarray(y.yarn_closed, bool), float(np.median(y.point_radius)))


def check_scene(folder: str) -> dict:
    """The figures and problems of the scene folder's yarn-gen.h5 and, if there,
    yarn-relax.h5 (the final yarns)."""
    generated = os.path.join(folder, "yarn-gen.h5")
    relaxed = os.path.join(folder, "yarn-relax.h5")
    X0, offsets, closed, radius = _arrays(generated)
    out = {"generated": generated, "final": generated, "yarns": int(len(offsets) - 1),
           "control_points": int(len(X0)), "problems": []}
    problems = out["problems"]
    problems += [f"{generated}: {p}" for p in yc.continuity_problems(X0, offsets, closed, radius)]
    X1 = None
    if os.path.exists(relaxed):
        X1, offsets1, closed1, radius1 = _arrays(relaxed)
        out["final"] = relaxed
        if (not np.array_equal(offsets, offsets1) or not np.array_equal(closed, closed1)
                or len(X1) != len(X0)):
            problems.append(f"{relaxed}: its yarns are not those of {generated} (other yarn "
                            "offsets, closed flags or point count)")
            X1 = None
        else:
            problems += [f"{relaxed}: {p}"
                         for p in yc.continuity_problems(X1, offsets, closed, radius)]
    final = X1 if X1 is not None else X0
    if np.isfinite(final).all():
        approach = yc.closest_approach(final, offsets, closed, radius)
        out["deepest_penetration"] = float(max(0.0, 1.0 - approach))
        bound = yc.MAX_PENETRATION if X1 is not None else 1.0 - yc.GENERATED_CLEARANCE
        out["penetration_bound"] = bound
        if out["deepest_penetration"] > bound:
            problems.append(f"{out['final']}: two pieces of yarn sink "
                            f"{out['deepest_penetration']:.2f} of a diameter into each other "
                            f"(the bound is {bound:g}" + (")" if X1 is not None else
                                                          " for generated yarns)"))
    if X1 is not None and np.isfinite(X1).all() and np.isfinite(X0).all():
        checked, flipped = sign_flips(X0 / radius, X1 / radius, chords(offsets, closed), 2.0,
                                      start_reach=yc.CROSSING_REACH)
        out["crossings_checked"], out["crossings_flipped"] = checked, flipped
        if flipped:
            problems.append(f"{relaxed}: {flipped} of {checked} crossings in contact changed "
                            "sides from the generated yarns (a yarn pulled through another)")
    out["ok"] = not problems
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folder", help="a scene's build folder (holding yarn-gen.h5)")
    args = ap.parse_args(argv)

    def body() -> int:
        if not os.path.exists(os.path.join(args.folder, "yarn-gen.h5")):
            raise SchemaError("no yarn-gen.h5 here", path=args.folder,
                              fix="build the scene's yarn stages first (make SCENE=...)")
        good, bad = (os.path.join(args.folder, n) for n in ("checks.json", "checks-failed.json"))
        for stale in (good, bad):          # an earlier result must not outlive this run
            if os.path.exists(stale):
                os.remove(stale)
        result = check_scene(args.folder)
        write_text(good if result["ok"] else bad, json.dumps(result, indent=1))
        figures = (f"{result['yarns']} yarns, {result['control_points']} control points; "
                   f"deepest penetration {result.get('deepest_penetration', float('nan')):.3f} "
                   f"of a diameter; crossings flipped {result.get('crossings_flipped', '-')} of "
                   f"{result.get('crossings_checked', '-')}")
        print(f"{PROG}: {result['final']}: {figures}", file=sys.stderr)
        if not result["ok"]:
            raise CheckFailed("; ".join(result["problems"]),
                              fix="look at the place in ParaView (open-in-paraview.py); "
                                  "relax longer, or lower tau")
        return 0

    return cli.run(PROG, body)


if __name__ == "__main__":
    sys.exit(main())
