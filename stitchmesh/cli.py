"""Shared command-line plumbing: arguments, logging to stderr, progress bars, error exits."""

from __future__ import annotations

import argparse
import logging
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass

from stitchmesh import __version__, interrupt
from stitchmesh.errors import StitchMeshError


def make_parser(prog: str, description: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=prog, description=description,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    parser.add_argument("-q", "--quiet", action="store_true", help="log warnings and errors only")
    parser.add_argument("-v", "--verbose", action="store_true", help="log debugging detail")
    return parser


def stage_parser(stage: str, description: str, input_help: str) -> argparse.ArgumentParser:
    """The parser of a stage's command: the common options, its input and output, and an
    epilog listing its parameters, views and side outputs from its declaration."""
    from stitchmesh import registry

    spec = registry.get(stage)
    parser = make_parser(spec.command or f"stitchmesh-stage {stage}", description)
    parser.epilog = stage_epilog(spec)
    add_stage_arguments(parser, stage, input_help)
    return parser


def add_stage_arguments(parser: argparse.ArgumentParser, stage: str, input_help: str) -> None:
    parser.add_argument("input", nargs="?", help=input_help)
    parser.add_argument("-o", "--output", help=f"output HDF5 file (default: <build>/<scene>/{stage}.h5)")
    parser.add_argument("--config", default=None,
                        help="pipeline.toml to read the scene and [%s] parameters from" % stage)
    parser.add_argument("--scene", help="scene in the config (default: its default_scene)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help=f"override a [{stage}] parameter (TOML value), repeatable")
    parser.add_argument("--vtk", action="store_true",
                        help="also write the .vtu views beside the output (as stitchmesh-export)")


def stage_epilog(spec) -> str:
    """The parameter reference of one stage, for --help."""
    import textwrap

    from stitchmesh.stagespec import toml_value

    lines = [f"parameters ([{spec.name}] in pipeline.toml, [scenes.<scene>.{spec.name}], or "
             "--set KEY=VALUE):"]
    for p in spec.parameters:
        kind = p.kind + (f", {p.range_text()}" if p.range_text() else "")
        unit = f" ({p.unit})" if p.unit else ""
        head = f"  {p.name} = {toml_value(p.default)}"
        body = f"[{kind}]{unit} {p.doc}"
        lines.append(head)
        lines += textwrap.wrap(body, width=92, initial_indent="      ", subsequent_indent="      ")
    if spec.views:
        lines.append("views (--vtk, or the scene's vtk output): "
                     + ", ".join(f"<output>{v if v.endswith(('.vtp', '.vtu')) else v + '.vtu'}"
                                 for v in spec.views))
    for side in spec.side_outputs:
        when = f" (with {side.when} = true)" if side.when else ""
        lines += textwrap.wrap(f"<output stem>{side.suffix}{when}: {side.doc}", width=92)
    return "\n".join(lines)


def setup_logging(prog: str, quiet: bool = False, verbose: bool = False) -> logging.Logger:
    logger = logging.getLogger("stitchmesh")
    logger.handlers.clear()
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"{prog}: %(message)s"))
    logger.addHandler(handler)
    logger.setLevel(logging.WARNING if quiet else logging.DEBUG if verbose else logging.INFO)
    logger.propagate = False
    return logger


def run(prog: str, body: Callable[[], int]) -> int:
    """Run a tool's body; input errors and a full disk become one message on stderr and exit
    code 2; SIGINT and SIGTERM stop it at the next safe point (interrupt.check: between steps,
    before an output is renamed into place) with 130 or 143, its outputs removed; a signal that
    arrives once every output is complete leaves them."""
    interrupt.install()
    try:
        interrupt.check()                      # a signal sent while the modules loaded
        code = body() or 0
        if interrupt.pending() is not None:
            print(f"{prog}: {interrupt.pending_name()} arrived after the outputs were complete; "
                  "they are kept", file=sys.stderr)
        return code
    except StitchMeshError as err:
        print(f"{prog}: error: {err}", file=sys.stderr)
        return err.exit_code
    except OSError as err:
        from stitchmesh.formats.atomic import disk_full_error, is_disk_full

        if not is_disk_full(err):
            raise
        # a full disk met outside an atomic write (the writers' own turn it into the error)
        print(f"{prog}: error: {disk_full_error(err, err.filename or 'an output of this run')}",
              file=sys.stderr)
        return 2
    except (interrupt.Interrupted, KeyboardInterrupt) as err:
        interrupt.ignore_further()
        name = err.args[0] if isinstance(err, interrupt.Interrupted) else "SIGINT"
        print(f"{prog}: interrupted by {name}; the output of this run was not written "
              "(or was removed)", file=sys.stderr)
        return getattr(err, "exit_code", 130)


def sibling(path: str, suffix: str) -> str:
    """``build/x/label.h5`` -> ``build/x/label<suffix>``."""
    return os.path.splitext(path)[0] + suffix


@dataclass
class StageRun:
    """What a stage runs on: source (input path, or a generator table for a stage that reads
    the scene's input mesh), resolved parameters, the scene (None without --config), output
    path, config path, and the folder relative paths in the parameters are taken from."""

    source: object
    params: dict
    scene: object
    output: str
    config: str | None
    base: str
    keys: dict = None

    def key(self, name: str) -> str:
        """The dotted key parameter ``name`` came from (``scenes.tube.pattern.edits``)."""
        return (self.keys or {}).get(name, name)

    @property
    def scene_name(self) -> str:
        return self.scene.name if self.scene is not None else ""


def default_source(pipe, scene, stage: str):
    """What a stage reads when no input is named: the scene's input for a stage that reads
    input meshes, else the output of the scene's latest stage before it whose file it reads."""
    from stitchmesh import registry
    from stitchmesh.errors import ConfigError
    from stitchmesh.stagespec import POLYGON_MESH

    spec = registry.get(stage)
    if POLYGON_MESH in spec.reads:
        return scene.input
    before = [s for s in scene.stages if registry.get(s).order < spec.order
              and registry.get(s).writes in spec.reads]
    if not before:
        raise ConfigError(f"scene {scene.name!r} runs no stage before {stage!r} that writes "
                          f"a {' or '.join(spec.reads)} file", path=pipe.path,
                          element=f"key scenes.{scene.name}.stages",
                          fix="name the input file on the command line")
    return os.path.join(pipe.build_dir, scene.name, f"{before[-1]}.h5")


def resolve_stage(args: argparse.Namespace, stage: str) -> StageRun:
    """Parameters from pipeline.toml (defaults, [stage], the scene's table, --set) or, with an
    input file and no --config, from the defaults and --set; the input defaults to what
    default_source names."""
    from stitchmesh import registry
    from stitchmesh.config import load_pipeline, parse_set_option
    from stitchmesh.errors import ConfigError

    overrides = parse_set_option(args.set, stage)
    config = args.config or ("pipeline.toml" if args.input is None else None)
    if config:
        pipe = load_pipeline(config)
        scene = pipe.scene(args.scene)
        params = pipe.stage_parameters(scene, stage, overrides)
        source = args.input or default_source(pipe, scene, stage)
        output = check_output_path(args.output or os.path.join(pipe.build_dir, scene.name,
                                                               f"{stage}.h5"))
        return StageRun(source, params, scene, output, config, pipe.base,
                        pipe.parameter_keys(scene, stage, overrides))
    if not args.output:
        raise ConfigError("--output is required when no --config is given", element="command line",
                          fix="add -o OUT.h5")
    params = registry.stage_defaults(stage)
    params.update(overrides)
    return StageRun(args.input, params, None, check_output_path(args.output), None, os.getcwd(),
                    {name: f"--set {name}" if name in overrides else name for name in params})


def check_output_path(path: str) -> str:
    """The output path, refused before any work when it is a folder or cannot be written."""
    from stitchmesh.errors import ConfigError

    if os.path.isdir(path):
        raise ConfigError("the output is a folder", path=path, element="--output",
                          fix="name a file, e.g. -o " + os.path.join(path, "out.h5"))
    folder = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(folder, exist_ok=True)
        import tempfile

        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise ConfigError(f"cannot write there ({exc.strerror or exc})", path=path,
                          element="--output", fix="choose a folder you can write to") from None
    return path


def write_views(path: str, log: logging.Logger) -> None:
    """The --vtk option: write the .vtu views of a stage file beside it."""
    from stitchmesh.export import export_file

    for written in export_file(path, check_types=False):   # the stage checked its types
        log.info("wrote %s", written)


def mark_faces(path: str, grid, said: str = "offending faces marked in") -> str:
    """Write a failed stage's view of the faces at fault (``<output>-error.vtu``) and return
    what its error's fix adds: ``<said> <path>``, or, on a full disk, that they could not be
    written, so that the stage's own error stays the one reported."""
    from stitchmesh.formats.atomic import DiskFullError
    from stitchmesh.formats.vtk import write_vtu

    try:
        write_vtu(path, grid)
    except DiskFullError as err:
        return f"the faces could not be marked in a view ({err})"
    return f"{said} {path}"
