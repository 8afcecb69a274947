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
import json
import math
import os
import shlex
import sys
from dataclasses import dataclass, field

from stitchmesh import registry
from stitchmesh.config import Pipeline, Scene, load_pipeline, stamp_text
from stitchmesh.errors import StitchMeshError
from stitchmesh.formats.atomic import write_text
from stitchmesh.makesafe import recipe_word, rule_path
from stitchmesh.stagespec import POLYGON_MESH, YARN_MODEL, StageSpec, toml_value

# writes $(2) into file $(1) only when it differs, so the file's time changes with its text
STAMP_FUNCTION = ("STITCHMESH_STAMP = printf '%s\\n' '$(subst ','\\'',$(2))' > $(1).$$$$.tmp; "
                  "if cmp -s $(1).$$$$.tmp $(1); then rm -f $(1).$$$$.tmp; "
                  "else mv $(1).$$$$.tmp $(1); fi")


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
    write_text(path, text)      # a temporary of its own: two runs of one folder at once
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
    files, folders = _named_files(spec, params, base)
    return [f for f, _ in files], [f for f, _ in folders]


def _named_files(spec: StageSpec, params: dict, base: str
                 ) -> tuple[list[tuple[str, str]], list[tuple[str, str]]]:
    """parameter_files with, for each file and folder, the parameter it comes from (a key
    relative to the stage's table: ``pattern_dirs[0]``, ``pattern_dirs[0]/x.ks``, ...)."""
    files, folders = [], []
    for p in spec.parameters:
        value = params[p.name]
        if p.kind == "file" and value:
            files.append((os.path.normpath(os.path.join(base, value)), p.name))
        elif p.kind == "folders":
            for i, folder in enumerate(value or []):
                folder = os.path.normpath(os.path.join(base, folder))
                folders.append((folder, f"{p.name}[{i}]"))
                if os.path.isdir(folder):
                    files += [(os.path.join(folder, f), f"{p.name}[{i}] (its file {f!r})")
                              for f in sorted(os.listdir(folder))
                              if os.path.isfile(os.path.join(folder, f))]
    if spec.depends is not None:
        files += [(os.path.normpath(os.path.join(base, f)), "(a file its parameters name)")
                  for f in spec.depends(params, base)]
    return _first_of_each([x for x in files if os.path.isfile(x[0])]), _first_of_each(folders)


def _first_of_each(pairs: list[tuple[str, str]]) -> list[tuple[str, str]]:
    """(path, key) pairs with each path kept once, where it first appears."""
    out: dict[str, str] = {}
    for path, key in pairs:
        out.setdefault(path, key)
    return list(out.items())


def _checked_files(pipe: Pipeline, scene: Scene, spec: StageSpec, params: dict
                   ) -> tuple[list[str], list[str]]:
    """parameter_files, each file and folder refused (naming its key) where a Make rule
    could not name it: a pattern folder holding ``p$(shell ...).ks`` runs nothing."""
    keys = pipe.parameter_keys(scene, spec.name)
    named_files, named_folders = _named_files(spec, params, pipe.base)
    for path, key in named_files + named_folders:
        param = key.split("[")[0].split(" ")[0]
        where = keys[param] + key[len(param):] if param in keys else f"{spec.name} {key}"
        rule_path(path, where, pipe.path)
    return [f for f, _ in named_files], [f for f, _ in named_folders]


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


@dataclass
class Step:
    """One job of a scene's build, the same for make and for the workflow engine.

    kind: "stage", "view", "picture", "sheet" or "checks"; name: the stage (or the picture's
    file stem); outputs: the files it makes (a stage's .h5 first, then its side outputs);
    inputs: the files it reads or depends on (the previous stage's file, files named by its
    parameters, its stamps); argv: the command (for a stage, without the program: the program
    is ``spec.make_variable`` / the default command, or the scene's own command line in
    ``shell``); threads, memory_mb: what it needs from a scheduler; timed: run through
    stitchmesh.timed, which writes ``<stage>.log`` and ``<stage>.run.json``."""

    kind: str
    scene: str
    name: str
    outputs: list[str]
    inputs: list[str]
    argv: list[str] = field(default_factory=list)
    spec: StageSpec | None = None
    shell: str = ""
    params_stamp: str = ""
    command_stamp: str = ""
    threads: int = 1
    memory_mb: int = 1024
    timed: bool = False
    previous: str = ""       # a stage's input file ("" for a generator input)
    folders: list[str] = field(default_factory=list)   # folders its parameters name


def _learned_memory(spec: StageSpec, record: str) -> int:
    """The declared memory, or 1.5 times the peak of the last run of this stage if larger."""
    try:
        with open(record, encoding="utf-8") as fh:
            peak = int(json.load(fh).get("peak_memory_bytes", 0))
    except (OSError, ValueError, TypeError):
        return spec.memory_mb
    return max(spec.memory_mb, math.ceil(1.5 * peak / 2 ** 20))


def scene_steps(pipe: Pipeline, scene: Scene, build: str, bin_dir: str) -> list[Step]:
    """Every job of one scene, in order; writes the scene's parameter stamps (only where they
    changed, so their times say when the parameters did)."""
    stages = registry.stages()
    rule_path(build, "BUILD (the build folder: make BUILD=... or --build)", pipe.path)
    rule_path(pipe.path, "CONFIG (the configuration file: make CONFIG=... or --config)",
              pipe.path, base=pipe.base)
    out = f"{build}/{scene.name}"
    steps: list[Step] = []
    pngs: list[str] = []
    previous = scene.input if isinstance(scene.input, str) else ""
    if previous:
        rule_path(previous, f"scenes.{scene.name}.input", pipe.path)
    for name in scene.stages:
        spec = stages[name]
        params = pipe.stage_parameters(scene, name)
        stamp, cmd_stamp = f"{out}/{name}.params", f"{out}/{name}.cmd"
        write_if_changed(stamp, stamp_text(pipe, scene, name))
        h5 = f"{out}/{name}.h5"
        files, folders = _checked_files(pipe, scene, spec, params)
        source = previous if (previous or POLYGON_MESH not in spec.reads) else ""
        argv = [source] if source else []
        argv += ["--config", pipe.path, "--scene", scene.name, "--output", h5]
        if spec.resume_argument:          # an interrupted run continues from its checkpoint
            argv.append(spec.resume_argument)
        shell = ""
        if name in scene.commands:
            fields = {"input": source, "output": h5, "config": pipe.path, "scene": scene.name,
                      "stage": spec.name, "params": stamp, "build": out}
            quoted = {k: shlex.quote(v) if v else "''" for k, v in fields.items()}
            shell = scene.commands[name].format(**quoted)
        made = [h5] + [f"{out}/{name}{s.suffix}" for s in spec.side_outputs_for(params)]
        steps.append(Step("stage", scene.name, name, made,
                          [d for d in (previous,) if d] + files, argv, spec, shell, stamp,
                          cmd_stamp, spec.threads,
                          _learned_memory(spec, f"{out}/{name}.run.json"), timed=True,
                          previous=previous, folders=folders))
        if "vtk" in scene.outputs and spec.views:
            steps.append(Step("view", scene.name, name,
                              [f"{out}/{name}{view_file(v)}" for v in spec.views], [h5],
                              [f"{bin_dir}/stitchmesh-export", h5]))
        if "pictures" in scene.outputs:
            shots = [(f"{name}{pic.suffix}", ["--color", pic.color, "--views", pic.views])
                     for pic in spec.pictures]
            shots += [(f"{name}-closeup-{_focus_name(c['focus'])}{'-' + str(i) if i else ''}",
                       ["--color", c["color"], "--views", c["view"],
                        f"--focus={_focus_arg(c['focus'])}", "--zoom", f"{c['zoom']:g}"])
                      for i, c in enumerate(x for x in scene.closeups if x["stage"] == name)]
            for stem, options in shots:
                png = f"{build}/pictures/{scene.name}-{stem}.png"
                steps.append(Step("picture", scene.name, stem, [png], [h5],
                                  [f"{bin_dir}/stitchmesh-render", h5, "-o", png, *options,
                                   "--up", scene.up]))
                pngs.append(png)
        previous = h5
    if pngs:                                   # every picture of the scene on one sheet
        sheet = f"{build}/pictures/{scene.name}-contact-sheet.png"
        steps.append(Step("sheet", scene.name, "contact-sheet", [sheet], list(pngs),
                          [f"{bin_dir}/python", "-m", "stitchmesh.contact_sheet", sheet, *pngs]))
    if "checks" in scene.outputs:              # the yarn checks of stitchmesh.checks
        yarn_files = [f"{out}/{n}.h5" for n in scene.stages if stages[n].writes == YARN_MODEL]
        steps.append(Step("checks", scene.name, "checks", [f"{out}/checks.json"], yarn_files,
                          [f"{bin_dir}/stitchmesh-checks", out], timed=True))
    return steps


def _shell_words(argv: list[str]) -> str:
    return " ".join(shlex.quote(a) for a in argv)


def _quoted(argv: list[str]) -> str:
    """argv as a make recipe line: every word quoted for the shell, ``$`` doubled."""
    return " ".join(recipe_word(a) for a in argv)


def rules(config: str, build: str, bin_dir: str) -> str:
    pipe = load_pipeline(config)
    stages = registry.stages()
    lines = [f"# generated by python -m stitchmesh.plan rules from {config}: do not edit",
             # the build folder these rules name: the Makefile writes them again for another
             # (a copied build folder must not build into the one it was copied from)
             f"STITCHMESH_RULES_BUILD := {os.path.abspath(build)}",
             "STITCHMESH_COMMA := ,", "STITCHMESH_LP := (", "STITCHMESH_RP := )",
             STAMP_FUNCTION, ""]
    lines += [f"{spec.make_variable} ?= {default_command(spec, bin_dir)}" for spec in stages.values()]
    lines += [f"STITCHMESH_TIMED ?= {bin_dir}/python -m stitchmesh.timed"]
    lines += ["", f"DEFAULT_SCENE := {pipe.default_scene}",
              f"ALL_SCENES := {' '.join(pipe.own_scenes)}",
              f"SWEEPS := {' '.join(pipe.sweeps)}",
              *[f"SWEEP_{name} := {' '.join(names)}" for name, names in pipe.sweeps.items()],
              "PICTURES :=", "SWEEP_PICTURES :=", ""]
    rules_deps = set()
    own = set(pipe.own_scenes)          # (make pictures leaves out the sweeps' scenes)
    for scene in pipe.scenes.values():
        out = f"{build}/{scene.name}"
        targets = []
        picture_list = "PICTURES" if scene.name in own else "SWEEP_PICTURES"
        for step in scene_steps(pipe, scene, build, bin_dir):
            targets += step.outputs
            if step.kind == "stage":
                spec, name = step.spec, step.name
                rules_deps.update(step.folders)
                if step.shell:
                    line, recorded = make_escape(step.shell), make_escape(
                        scene.commands[name]).translate(CALL_ARGUMENT)
                else:
                    line = f"$({spec.make_variable}) {_quoted(step.argv)}"
                    recorded = f"$({spec.make_variable})"
                n_prev = 1 if step.inputs and step.inputs[0] == step.previous else 0
                deps = (step.inputs[:n_prev] + [step.params_stamp, step.command_stamp]
                        + step.inputs[n_prev:])
                made = step.outputs
                lines += [f"{step.params_stamp}:", f"\t@{bin_dir}/python -m stitchmesh.plan stamp "
                          f"--config {recipe_word(pipe.path)} --scene {recipe_word(scene.name)} "
                          f"--stage {recipe_word(name)} --output $@", "",
                          f"{step.command_stamp}: FORCE", f"\t@mkdir -p {out}",
                          f"\t@$(call STITCHMESH_STAMP,$@,{recorded})", "",
                          f"{' '.join(made)} &: {' '.join(deps)} $(INSTALLED)",
                          f"\t@rm -f {' '.join(made[1:])}" if len(made) > 1 else None,
                          f"\t{_timed(line, bool(step.shell), out, name)}", ""]
            elif step.kind == "view":
                lines += [f"{' '.join(step.outputs)} &: {step.inputs[0]}",
                          f"\t{bin_dir}/stitchmesh-export $<", ""]
            elif step.kind == "picture":
                png = step.outputs[0]
                lines += [f"{png}: {step.inputs[0]}", "\t@mkdir -p $(@D)",
                          f"\t{_quoted(step.argv[:1])} $< -o $@ {_quoted(step.argv[4:])}", "",
                          f"{picture_list} += {png}"]
            elif step.kind == "sheet":
                lines += [f"{step.outputs[0]}: {' '.join(step.inputs)}",
                          f"\t{bin_dir}/python -m stitchmesh.contact_sheet $@ $^", "",
                          f"{picture_list} += {step.outputs[0]}"]
            elif step.kind == "checks":
                lines += [f"{step.outputs[0]}: {' '.join(step.inputs)} $(INSTALLED)",
                          f"\t{_timed(_quoted(step.argv), False, out, 'checks')}", ""]
        lines += [f".PHONY: scene-{scene.name}", f"scene-{scene.name}: {' '.join(targets)}", ""]
    sources = sorted(registry.sources().values())
    lines += [f"{build}/rules.mk: {' '.join(sorted(rules_deps) + sources)}", ""]
    return "\n".join(line for line in lines if line is not None) + "\n"


def _rule_name(scene: str, step: Step, seen: set) -> str:
    """A Snakemake rule name (an identifier) for a step, unique in the workflow."""
    base = _ident(f"{scene}__{step.kind}_{step.name}")
    name, k = base, 1
    while name in seen:
        k += 1
        name = f"{base}_{k}"
    seen.add(name)
    return name


def _snake_shell(text: str) -> str:
    """A shell line for Snakemake, whose shell strings are str.format templates: braces
    doubled, then the job's thread count passed to our kernels."""
    return text.replace("{", "{{").replace("}", "}}")


def snakefile(config: str, build: str, bin_dir: str) -> str:
    """The Snakemake workflow of every scene: the same jobs, files, stamps, logs and run
    records as the Make rules (both come from scene_steps), each with the threads and memory
    its stage declares, so a cluster executor can place it (docs/BATCH.md, "On a cluster")."""
    pipe = load_pipeline(config)
    timed = f"{bin_dir}/python -m stitchmesh.timed"
    lines = [f"# generated by python -m stitchmesh.plan snakefile from {config}: do not edit",
             "# run: snakemake -s THIS_FILE --cores 2 --keep-going [scene_<name> ...]", "",
             f"SCENES = {pipe.own_scenes!r}",
             f"SWEEPS = {dict(pipe.sweeps)!r}", "",
             "localrules: all, " + ", ".join(f"scene_{_ident(n)}" for n in pipe.scenes), "",
             "rule all:", "    input:", "ALL_TARGETS", ""]
    seen: set = set()
    own: list[str] = []
    for scene in pipe.scenes.values():
        out = f"{build}/{scene.name}"
        targets = []
        for step in scene_steps(pipe, scene, build, bin_dir):
            targets += step.outputs
            inputs = list(step.inputs)
            if step.kind == "stage":
                spec = step.spec
                program = default_command(spec, bin_dir)
                # the command stamp holds what make's would: the program (or the scene's own
                # command line), so switching between make and the engine rebuilds nothing
                write_if_changed(step.command_stamp, (scene.commands[step.name]
                                                      if step.shell else program) + "\n")
                inputs = inputs[:1] + [step.params_stamp, step.command_stamp] + inputs[1:]
                line = step.shell or f"{program} {_shell_words(step.argv)}"
                if step.shell:
                    line = f"/bin/sh -c {shlex.quote(line)}"
                command = (f"{timed} {out}/{step.name}.run.json {out}/{step.name}.log -- "
                           f"{_snake_shell(line)}")
                # the threads the scheduler gave the job, unless STITCHMESH_THREADS is set
                command = "STITCHMESH_THREADS=${{STITCHMESH_THREADS:-{threads}}} " + command
                if step.outputs[1:]:
                    command = f"rm -f {' '.join(step.outputs[1:])}; {command}"
            elif step.timed:
                command = (f"{timed} {out}/{step.name}.run.json {out}/{step.name}.log -- "
                           f"{_snake_shell(_shell_words(step.argv))}")
            else:
                command = _snake_shell(_shell_words(step.argv))
            lines += [f"rule {_rule_name(scene.name, step, seen)}:",
                      f"    input: {', '.join(repr(f) for f in inputs)}" if inputs else None,
                      f"    output: {', '.join(repr(f) for f in step.outputs)}",
                      f"    log: {out + '/' + step.name + '.log'!r}" if step.timed else None,
                      f"    threads: {step.threads}",
                      f"    resources: mem_mb={step.memory_mb}",
                      f"    shell: {command!r}", ""]
        lines += [f"rule scene_{_ident(scene.name)}:",
                  f"    input: {', '.join(repr(f) for f in targets)}", ""]
        if scene.name in pipe.own_scenes:
            own += targets
    at = lines.index("ALL_TARGETS")
    lines[at:at + 1] = [f"        {f!r}," for f in own]
    return "\n".join(line for line in lines if line is not None) + "\n"


def _ident(name: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in name)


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
                f"`{spec.make_variable}`; a workflow engine gives it {spec.threads} "
                f"thread{'s' if spec.threads > 1 else ''} and {spec.memory_mb} MiB."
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
    w = sub.add_parser("snakefile", help="print the Snakemake workflow of every scene")
    w.add_argument("--config", default="pipeline.toml")
    w.add_argument("--build", default="build")
    w.add_argument("--bin", default=".venv/bin")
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
        elif args.command == "snakefile":
            sys.stdout.write(snakefile(args.config, args.build, args.bin))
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
