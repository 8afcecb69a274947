"""stitchmesh-pattern: stitch types, text patterns, cables and edits (paper 4.2, 4.5, 5.3).

Reads a stitch-mesh file (from tessellate, or an earlier pattern run) and runs the ordered edit
list of [pattern] edits in pipeline.toml: tiled patterns from the library (patterns/) over
regions, alternating types, and the low-level edits (set_type, set_cable, split_course,
collapse_course, add_wale, remove_wale, shift_wale). Writes the edited stitch mesh; every face's
stitch type fits its counts and every tessellate invariant holds, or it exits 2 naming the edit
and the invariant, and writes nothing.

examples:
  stitchmesh-pattern build/tube/tessellate.h5 --config pipeline.toml --scene tube -o pattern.h5
  stitchmesh-pattern stitches.h5 -o ribbed.h5 --set 'edits=[{op="pattern", pattern="rib-2x2"}]'
  stitchmesh-pattern --list-stitches          # the catalog, with shapes and colours
  stitchmesh-pattern --check my.pattern       # parse and validate a pattern file (or .ks)
  stitchmesh-pattern --from-knitspeak lace.ks # a KnitSpeak file in our text format
  stitchmesh-pattern --to-knitspeak rib-2x2   # a pattern (name or file) as KnitSpeak
  stitchmesh-pattern pattern.h5 --extract 1:7 # the text of stitch rows 1..6
"""

from __future__ import annotations

import os
import sys
import time

from stitchmesh import cli
from stitchmesh.catalog import check_mesh_types, load_catalog
from stitchmesh.registry import stage_defaults
from stitchmesh.errors import ConfigError
from stitchmesh.formats.atomic import removed_on_failure
from stitchmesh.formats.hdf5 import (KIND_STITCH, StageFile, file_sha256, provenance,
                                     read_stage_file, write_stage_file)
from stitchmesh.stages.pattern.kernel import region_pattern, run_edits
from stitchmesh.stages.pattern.knitspeak_export import format_knitspeak
from stitchmesh.stages.pattern.knitspeak_pattern import MAX_REPEATS
from stitchmesh.stages.pattern.library import PatternLibrary
from stitchmesh.stages.pattern.spec import STAGE
from stitchmesh.stages.pattern.textformat import format_pattern

PROG = "stitchmesh-pattern"


def _catalog(params, base: str):
    """The stitch-type catalog of ``params`` (a Params or a mapping of every [pattern]
    parameter): the built-in types and those of its stitch_types folders (relative to base)."""
    return load_catalog([os.path.join(base, f) for f in STAGE.params(params).stitch_types])


def _listings(args) -> int | None:
    base = os.getcwd()
    params = stage_defaults("pattern")
    if args.list_stitches:
        for st in sorted(_catalog(params, base).types.values(), key=lambda s: (s.shapes, s.name)):
            shapes = ", ".join(f"{b}-{t}" for b, t in st.shapes) or "cable face"
            print(f"{st.name:<10} {shapes:<22} {st.colour}  {st.description}")
        print("twisted variants: a _1 or _-1 after an action letter, e.g. k_1, y_-1, k_1y")
        return 0
    if args.list_patterns:
        lib = PatternLibrary(_catalog(params, base))
        for name, path in lib.names().items():
            p = lib.load_file(path)
            kind = "changes stitch counts" if p.changes_topology else "stitch types"
            print(f"{name:<22} {p.width:>3} x {p.height:<3} {p.tiling:<8} {kind}"
                  f"{', cables' if p.has_cables else ''}  {p.description}")
        return 0
    if not 0 <= args.repeats <= MAX_REPEATS:
        raise ConfigError(f"--repeats {args.repeats} is not 0 to {MAX_REPEATS}",
                          element="--repeats", fix="use 0 (one period) or 1 to 64")
    if args.check:
        lib = PatternLibrary(_catalog(params, base))
        for path in args.check:
            p = lib.load_file(path, args.repeats if path.endswith(".ks") else 0)
            print(f"{path}: {p.width} stitches x {p.height} rows, ok")
        return 0
    if args.from_knitspeak:
        lib = PatternLibrary(_catalog(params, base))
        sys.stdout.write(format_pattern(lib.load_file(args.from_knitspeak, args.repeats)))
        return 0
    if args.to_knitspeak:
        catalog = _catalog(params, base)
        p = PatternLibrary(catalog)(args.to_knitspeak, "--to-knitspeak")
        sys.stdout.write(format_knitspeak(p, catalog, flat=args.flat))
        return 0
    return None


def _body(args) -> int:
    log = cli.setup_logging(PROG, args.quiet, args.verbose)
    listed = _listings(args)
    if listed is not None:
        return listed
    if args.extract:
        try:
            start, stop = (int(x) for x in args.extract.split(":"))
        except ValueError:
            raise ConfigError(f"--extract {args.extract!r} is not START:STOP", element="--extract",
                              fix="write e.g. --extract 0:6 (stitch rows 0 to 5)") from None
        sf = read_stage_file(args.input, expect=(KIND_STITCH,))
        sys.stdout.write(format_pattern(region_pattern(sf.mesh, (start, stop))))
        return 0
    run = cli.resolve_stage(args, "pattern")
    with removed_on_failure(run.output):      # a failed run leaves no output behind
        _pattern(args, log, run)
    return 0


def _pattern(args, log, run: cli.StageRun) -> None:
    source, params, scene, output, config, base = (run.source, run.params, run.scene_name,
                                                   run.output, run.config, run.base)
    t0 = time.perf_counter()
    p = STAGE.params(params)
    catalog = _catalog(p, base)
    library = PatternLibrary(catalog, p.pattern_dirs, base)
    sf = read_stage_file(source, expect=(KIND_STITCH,))
    check_mesh_types(sf.mesh, catalog, source)
    log.info("input %s: %d stitch faces in %d rows", source, sf.mesh.n_faces, sf.mesh.n_rows())
    # patterns named in the edit list are parsed before any work
    for i, edit in enumerate(p.edits):
        if edit["op"] == "pattern":
            library(edit["pattern"], f"{run.key('edits')}[{i}]", edit.get("repeats", 0))
    result = run_edits(sf.mesh, sf.input_mesh, p.edits, catalog, library,
                       p.tags, path=config or source, log=log.info,
                       key=run.key("edits"))
    for note in result.notes:
        log.info(note)
    attrs = provenance("pattern", params, source, sf.attrs.get("units", "unitless"), scene,
                       file_sha256(source))
    write_stage_file(output, StageFile(KIND_STITCH, result.mesh, attrs, result.input_mesh))
    log.info("wrote %s (%d faces) in %.2f s", output, result.mesh.n_faces, time.perf_counter() - t0)
    if args.vtk:
        cli.write_views(output, log)


def main(argv: list[str] | None = None) -> int:
    parser = cli.stage_parser("pattern", __doc__,
                              "stitch-mesh file (default: the scene's stage before pattern)")
    parser.add_argument("--list-stitches", action="store_true", help="print the stitch-type catalog")
    parser.add_argument("--list-patterns", action="store_true", help="print the pattern library")
    parser.add_argument("--check", nargs="+", metavar="FILE", help="parse and validate pattern files")
    parser.add_argument("--from-knitspeak", metavar="FILE.ks",
                        help="print a KnitSpeak file as a pattern in our text format")
    parser.add_argument("--to-knitspeak", metavar="PATTERN",
                        help="print a pattern (library name or file) as KnitSpeak")
    parser.add_argument("--flat", action="store_true",
                        help="with --to-knitspeak: flat rows, the even ones worked from the "
                             "wrong side (default: rounds)")
    parser.add_argument("--repeats", type=int, default=0, metavar="N",
                        help="KnitSpeak: 0 cuts one period of the *...* repeat (default); N "
                             "keeps whole rows with N repeats and the edge stitches")
    parser.add_argument("--extract", metavar="START:STOP",
                        help="print stitch rows START..STOP-1 of the input as pattern text")
    args = parser.parse_args(argv)
    return cli.run(PROG, lambda: _body(args))


if __name__ == "__main__":
    sys.exit(main())
