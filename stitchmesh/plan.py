"""Makefile rules generated from pipeline.toml and the stage declarations
(``python -m stitchmesh.plan rules``), and the parameter reference (``... plan docs``).

For every scene and every stage it runs, ``<build>/<scene>/<stage>.h5`` (with the side outputs
the stage declares, as one grouped target) depends on the previous stage's file (or the input
mesh), on a parameter stamp ``<stage>.params`` rewritten only when what the stage reads from
pipeline.toml changes, on a command stamp ``<stage>.cmd`` rewritten only when the program that
runs the stage changes, and on the files its parameters name (labels files, pattern files,
stitch-type folders). With the ``vtk`` output, the views the stage declares are made from the
.h5 by stitchmesh-export; with ``pictures``, its pictures by stitchmesh-render and the
scene's contact sheet of them all (stitchmesh.contact_sheet); with ``checks``, the yarn
checks (stitchmesh-checks) into ``<build>/<scene>/checks.json``.

A stage runs as ``$(VAR) [INPUT] --config CONFIG --scene SCENE --output OUTPUT`` where VAR is
its make variable (``MESH_RELAX`` for mesh-relax), so ``make TESSELLATE=./my-tessellate`` swaps
a program in; a scene's ``commands`` table in pipeline.toml names a command line instead.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys

from stitchmesh import registry
from stitchmesh.config import Pipeline, Scene, load_pipeline, stamp_text
from stitchmesh.errors import StitchMeshError
from stitchmesh.stagespec import POLYGON_MESH, StageSpec, toml_value

# writes $(2) into file $(1) only when it differs, so the file's time changes with its text
STAMP_FUNCTION = ("STITCHMESH_STAMP = printf '%s\\n' '$(subst ','\\'',$(2))' > $(1).tmp; "
                  "if cmp -s $(1).tmp $(1); then rm -f $(1).tmp; else mv $(1).tmp $(1); fi")


# characters a $(call ...) argument cannot hold literally, as make variables
CALL_ARGUMENT = str.maketrans({",": "$(STITCHMESH_COMMA)", "(": "$(STITCHMESH_LP)",
                               ")": "$(STITCHMESH_RP)"})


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


def make_escape(text: str) -> str:
    """Text for a make rule: ``$`` doubled."""
    return text.replace("$", "$$")


def default_command(spec: StageSpec, bin_dir: str) -> str:
    return f"{bin_dir}/{spec.command}" if spec.command else f"{bin_dir}/stitchmesh-stage {spec.name}"


def parameter_files(spec: StageSpec, params: dict, base: str) -> tuple[list[str], list[str]]:
    """(files, folders) the stage's parameters name: ``file`` parameters, the files in
    ``folders`` parameters, and what the stage's ``depends`` adds. Missing files are left out
    (the stage refuses them itself, naming the key)."""
    files, folders = [], []
    for p in spec.parameters:
        value = params.get(p.name)
        if p.kind == "file" and value:
            files.append(os.path.normpath(os.path.join(base, value)))
        elif p.kind == "folders":
            for folder in value or []:
                folder = os.path.normpath(os.path.join(base, folder))
                folders.append(folder)
                if os.path.isdir(folder):
                    files += [os.path.join(folder, f) for f in sorted(os.listdir(folder))
                              if os.path.isfile(os.path.join(folder, f))]
    if spec.depends is not None:
        files += [os.path.normpath(os.path.join(base, f)) for f in spec.depends(params, base)]
    unique = list(dict.fromkeys(f for f in files if os.path.isfile(f)))
    return unique, list(dict.fromkeys(folders))


def _command_line(pipe: Pipeline, scene: Scene, spec: StageSpec, source: str, output: str,
                  stamp: str, out_dir: str) -> str:
    """The recipe line that runs one stage of one scene."""
    if spec.name in scene.commands:
        fields = {"input": source, "output": output, "config": pipe.path, "scene": scene.name,
                  "stage": spec.name, "params": stamp, "build": out_dir}
        quoted = {k: shlex.quote(v) if v else "''" for k, v in fields.items()}
        return make_escape(scene.commands[spec.name].format(**quoted))
    args = [source] if source else []
    args += ["--config", pipe.path, "--scene", scene.name, "--output", output]
    if spec.resume_argument:          # an interrupted run continues from its checkpoint
        args.append(spec.resume_argument)
    return f"$({spec.make_variable}) " + " ".join(make_escape(shlex.quote(a)) for a in args)


def _timed(line: str, shell: bool, out: str, stage: str) -> str:
    """The recipe line run through stitchmesh.timed, which keeps ``<stage>.log`` (its stderr)
    and ``<stage>.run.json`` (exit status, seconds, peak memory) for the batch report; a
    scene's own command line runs in a shell."""
    command = f"/bin/sh -c {shlex.quote(line)}" if shell else line
    return f"$(STITCHMESH_TIMED) {out}/{stage}.run.json {out}/{stage}.log -- {command}"


def _focus_name(focus) -> str:
    """A close-up's name: its focus (top, bottom, cable), or "point" for a point."""
    return "point" if isinstance(focus, list) else str(focus)


def _focus_arg(focus) -> str:
    """--focus's value (written --focus=VALUE: a point's x may be negative, like an option)."""
    return ",".join(f"{x:.9g}" for x in focus) if isinstance(focus, list) else str(focus)


def rules(config: str, build: str, bin_dir: str) -> str:
    pipe = load_pipeline(config)
    stages = registry.stages()
    lines = [f"# generated by python -m stitchmesh.plan rules from {config}: do not edit",
             "STITCHMESH_COMMA := ,", "STITCHMESH_LP := (", "STITCHMESH_RP := )",
             STAMP_FUNCTION, ""]
    lines += [f"{spec.make_variable} ?= {default_command(spec, bin_dir)}" for spec in stages.values()]
    lines += [f"STITCHMESH_TIMED ?= {bin_dir}/python -m stitchmesh.timed"]
    lines += ["", f"DEFAULT_SCENE := {pipe.default_scene}", f"ALL_SCENES := {' '.join(pipe.scenes)}",
              "PICTURES :=", ""]
    rules_deps = set()
    for scene in pipe.scenes.values():
        out = f"{build}/{scene.name}"
        targets, pngs = [], []
        previous = scene.input if isinstance(scene.input, str) else ""
        for name in scene.stages:
            spec = stages[name]
            params = pipe.stage_parameters(scene, name)
            stamp, cmd_stamp = f"{out}/{name}.params", f"{out}/{name}.cmd"
            write_if_changed(stamp, stamp_text(pipe, scene, name))
            h5 = f"{out}/{name}.h5"
            files, folders = parameter_files(spec, params, pipe.base)
            rules_deps.update(folders)
            source = previous if (previous or POLYGON_MESH not in spec.reads) else ""
            line = _command_line(pipe, scene, spec, source, h5, stamp, out)
            recorded = (make_escape(scene.commands[name]).translate(CALL_ARGUMENT)
                        if name in scene.commands
                        else f"$({spec.make_variable})")
            made = [h5] + [f"{out}/{name}{s.suffix}" for s in spec.side_outputs_for(params)]
            deps = [d for d in (previous, stamp, cmd_stamp) if d] + files
            lines += [f"{stamp}:", f"\t@{bin_dir}/python -m stitchmesh.plan stamp --config "
                      f"{make_escape(shlex.quote(pipe.path))} --scene {scene.name} --stage "
                      f"{name} --output $@", "",
                      f"{cmd_stamp}: FORCE", f"\t@mkdir -p {out}",
                      f"\t@$(call STITCHMESH_STAMP,$@,{recorded})", "",
                      f"{' '.join(made)} &: {' '.join(deps)} $(INSTALLED)",
                      f"\t@rm -f {' '.join(made[1:])}" if len(made) > 1 else None,
                      f"\t{_timed(line, name in scene.commands, out, name)}", ""]
            targets += made
            if "vtk" in scene.outputs and spec.views:
                vtus = " ".join(f"{out}/{name}{view_file(v)}" for v in spec.views)
                lines += [f"{vtus} &: {h5}", f"\t{bin_dir}/stitchmesh-export $<", ""]
                targets += vtus.split()
            if "pictures" in scene.outputs:
                shots = [(f"{name}{pic.suffix}", f"--color {pic.color} --views {pic.views}")
                         for pic in spec.pictures]
                shots += [(f"{name}-closeup-{_focus_name(c['focus'])}{'-' + str(i) if i else ''}",
                           f"--color {c['color']} --views {c['view']} "
                           f"--focus={_focus_arg(c['focus'])} "
                           f"--zoom {c['zoom']:g}")
                          for i, c in enumerate(x for x in scene.closeups if x["stage"] == name)]
                for stem, options in shots:
                    png = f"{build}/pictures/{scene.name}-{stem}.png"
                    lines += [f"{png}: {h5}", "\t@mkdir -p $(@D)",
                              f"\t{bin_dir}/stitchmesh-render $< -o $@ {options} --up {scene.up}",
                              "", f"PICTURES += {png}"]
                    targets.append(png)
                    pngs.append(png)
            previous = h5
        if pngs:                               # every picture of the scene on one sheet
            sheet = f"{build}/pictures/{scene.name}-contact-sheet.png"
            lines += [f"{sheet}: {' '.join(pngs)}",
                      f"\t{bin_dir}/python -m stitchmesh.contact_sheet $@ $^", "",
                      f"PICTURES += {sheet}"]
            targets.append(sheet)
        if "checks" in scene.outputs:          # the yarn checks of stitchmesh.checks
            yarn_files = [f"{out}/{n}.h5" for n in ("yarn-gen", "yarn-relax") if n in scene.stages]
            lines += [f"{out}/checks.json: {' '.join(yarn_files)} $(INSTALLED)",
                      f"\t{_timed(f'{bin_dir}/stitchmesh-checks {out}', False, out, 'checks')}",
                      ""]
            targets.append(f"{out}/checks.json")
        lines += [f".PHONY: scene-{scene.name}", f"scene-{scene.name}: {' '.join(targets)}", ""]
    sources = sorted(registry.sources().values())
    lines += [f"{build}/rules.mk: {' '.join(sorted(rules_deps) + sources)}", ""]
    return "\n".join(line for line in lines if line is not None) + "\n"


def view_file(suffix: str) -> str:
    """The file name ending of a declared view: ``.vtu`` unless the suffix names its own."""
    return suffix if suffix.endswith((".vtp", ".vtu")) else f"{suffix}.vtu"


def parameter_reference() -> str:
    """docs/PARAMETERS.md: every installed stage's parameters, from its declaration."""
    out = ["# Stage parameters", "",
           "Generated from the stage declarations by `python -m stitchmesh.plan docs` (`make docs`);",
           "do not edit. Each stage reads its table `[<stage>]` of pipeline.toml, then the scene's",
           "`[scenes.<scene>.<stage>]`, then `--set KEY=VALUE` on its command line.", ""]
    for spec in registry.stages().values():
        out += [f"## {spec.name}", "",
                f"{spec.summary[0].upper()}{spec.summary[1:]}"
                + (f" (paper {spec.paper})." if spec.paper else "."), "",
                f"Reads {' or '.join(f'`{k}`' for k in spec.reads)}, writes `{spec.writes}`; "
                f"command `{spec.command or 'stitchmesh-stage ' + spec.name}`, make variable "
                f"`{spec.make_variable}`."
                + (f" Reads the scene's {', '.join(f'`{s}`' for s in spec.scene_settings)}."
                   if spec.scene_settings else ""), "",
                "| parameter | default | kind | allowed | meaning |", "|---|---|---|---|---|"]
        for p in spec.parameters:
            doc = p.doc + (f" ({p.unit})" if p.unit else "")
            out.append(f"| `{p.name}` | `{toml_value(p.default)}` | {p.kind} | "
                       f"{p.range_text().replace('|', '/')} | {doc.replace('|', '/')} |")
        extra = [f"- `<stage>{view_file(v)}` (view)" for v in spec.views]
        extra += [f"- `<stage>{s.suffix}`" + (f" (with `{s.when} = true`)" if s.when else "")
                  + f": {s.doc}" for s in spec.side_outputs]
        extra += [f"- `pictures/<scene>-{spec.name}{p.suffix}.png` (picture): {p.doc}"
                  for p in spec.pictures]
        if spec.history:
            extra.append("- history variables: " + ", ".join(
                f"`{k}` ({v.units})" for k, v in spec.history.items()))
        out += ["", "Files beside its output:", "", *extra, ""]
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m stitchmesh.plan", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    r = sub.add_parser("rules", help="print Makefile rules for every scene")
    r.add_argument("--config", default="pipeline.toml")
    r.add_argument("--build", default="build")
    r.add_argument("--bin", default=".venv/bin")
    sub.add_parser("docs", help="print the parameter reference (docs/PARAMETERS.md)")
    st = sub.add_parser("stamp", help="write one stage's parameter stamp (a deleted build "
                                      "folder's stamps are made again by make)")
    st.add_argument("--config", default="pipeline.toml")
    st.add_argument("--scene", required=True)
    st.add_argument("--stage", required=True)
    st.add_argument("--output", required=True)
    args = parser.parse_args(argv)
    try:
        if args.command == "rules":
            sys.stdout.write(rules(args.config, args.build, args.bin))
        elif args.command == "stamp":
            pipe = load_pipeline(args.config)
            write_if_changed(args.output, stamp_text(pipe, pipe.scene(args.scene), args.stage))
        else:
            sys.stdout.write(parameter_reference())
    except StitchMeshError as err:
        print(f"stitchmesh: error: {err}", file=sys.stderr)
        return err.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
