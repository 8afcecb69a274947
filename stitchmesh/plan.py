"""Makefile rules generated from pipeline.toml (``python -m stitchmesh.plan rules``).

For every scene and every stage it names: ``<build>/<scene>/<stage>.h5`` depends on the
previous stage's file (or the input mesh), and on a parameter stamp ``<stage>.params`` that is
rewritten only when what the stage reads from pipeline.toml changes; with the ``vtk`` output,
``<stage>.vtu`` and ``<stage>-edges.vtu`` are made from the .h5 by stitchmesh-export.
"""

from __future__ import annotations

import argparse
import os
import sys

from stitchmesh.config import load_pipeline, stamp_text
from stitchmesh.errors import StitchMeshError


def write_if_changed(path: str, text: str) -> bool:
    """Write ``text`` to ``path`` unless it already holds exactly that (keeps the mtime)."""
    try:
        with open(path, encoding="utf-8") as fh:
            if fh.read() == text:
                return False
    except FileNotFoundError:
        pass
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    tmp = path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        fh.write(text)
    os.replace(tmp, path)
    return True


def rules(config: str, build: str, bin_dir: str) -> str:
    pipe = load_pipeline(config)
    lines = [f"DEFAULT_SCENE := {pipe.default_scene}", f"ALL_SCENES := {' '.join(pipe.scenes)}", ""]
    for scene in pipe.scenes.values():
        out = f"{build}/{scene.name}"
        targets = []
        previous = scene.input if isinstance(scene.input, str) else ""
        for stage in scene.stages:
            stamp = f"{out}/{stage}.params"
            write_if_changed(stamp, stamp_text(pipe, scene, stage))
            h5 = f"{out}/{stage}.h5"
            deps = " ".join(x for x in (previous, stamp) if x)
            # stages after label read the previous stage's file, named explicitly
            source = f"{previous} " if stage != "label" else ""
            lines += [f"{h5}: {deps} $(INSTALLED)",
                      f"\t{bin_dir}/stitchmesh-{stage} {source}--config {config} "
                      f"--scene {scene.name} --output $@", ""]
            targets.append(h5)
            if "vtk" in scene.outputs:
                vtus = f"{out}/{stage}.vtu {out}/{stage}-edges.vtu"
                if stage != "label":      # stitch-mesh files also carry their input mesh
                    vtus += f" {out}/{stage}-input.vtu"
                lines += [f"{vtus} &: {h5}", f"\t{bin_dir}/stitchmesh-export $<", ""]
                targets += vtus.split()
            previous = h5
        lines += [f".PHONY: scene-{scene.name}", f"scene-{scene.name}: {' '.join(targets)}", ""]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m stitchmesh.plan", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("rules", help="print Makefile rules for every scene")
    r.add_argument("--config", default="pipeline.toml")
    r.add_argument("--build", default="build")
    r.add_argument("--bin", default=".venv/bin")
    args = parser.parse_args(argv)
    try:
        sys.stdout.write(rules(args.config, args.build, args.bin))
    except StitchMeshError as err:
        print(f"stitchmesh: error: {err}", file=sys.stderr)
        return err.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
