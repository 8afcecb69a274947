"""pipeline.toml: scenes and stage parameters, validated on load.

Every problem (unknown key, wrong type, impossible value) raises ConfigError naming the key by
its dotted path, e.g. ``scenes.tube.label.seeds[0].lowest``. What each stage's table may hold
comes from the stage's own declaration (stitchmesh.registry): nothing here knows a stage.

Stage parameters resolve as: the stage's defaults, then the top-level ``[<stage>]`` table, then
the scene's ``[scenes.<name>.<stage>]`` table, then ``--set`` overrides on the command line.
"""

from __future__ import annotations

import json
import math
import os
import string
import tomllib
from dataclasses import dataclass, field

from stitchmesh import registry
from stitchmesh.errors import ConfigError
from stitchmesh.formats.schema import UNITS
from stitchmesh.makesafe import check_name
from stitchmesh.sweeps import expand_sweeps
from stitchmesh.stagespec import (POLYGON_MESH, YARN_MODEL, StageSpec, check_make_safe_path,
                                  expect, is_point, unknown_keys)

OUTPUTS = ("vtk", "pictures", "checks")
MAX_GENERATOR_COUNT = 100_000
MAX_GENERATOR_FACES = 10_000_000
SCENE_KEYS = {"description", "input", "units", "stitch_size", "stages", "outputs", "commands",
              "up", "closeups", "paper", "yarn", "gauge"}
GAUGE_KEYS = ("stitches", "rows", "per")
MAX_GAUGE_COUNT = 1000          # stitches or rows per `per`
YARN_KEYS = ("diameter", "loop_length")
# a loop's length over the stitch's larger side (Munden's dry-relaxed plain knit: l = 3.8 x the
# course width = 5.0 x the wale height); outside this range no stitch of that size is made of it
LOOP_PER_STITCH = (1.0, 20.0)
UP_AXES = ("x", "y", "z", "-x", "-y", "-z")
CLOSEUP_KEYS = {"stage": None, "focus": ("top", "bottom", "cable"), "view": ("top", "bottom", "front",
                "back", "side", "iso"), "zoom": None, "color": None}
# the fields a scene's stage command may name, filled in by the generated Make rules
COMMAND_FIELDS = {"input": "the input file (empty for a generator input)",
                  "output": "the output file", "config": "pipeline.toml", "scene": "the scene",
                  "stage": "the stage", "params": "the resolved parameters as JSON (the stamp)",
                  "build": "the scene's build folder"}


@dataclass
class Scene:
    """A resolved scene. input: a path (absolute) or {"generator": name, ...parameters};
    commands: stage -> command template that runs instead of the installed stage."""

    name: str
    input: str | dict
    units: str
    stitch_size: tuple[float, float]
    stages: list[str]
    outputs: list[str]
    description: str = ""
    stage_overrides: dict = field(default_factory=dict)
    commands: dict = field(default_factory=dict)
    up: str = "y"
    closeups: list = field(default_factory=list)
    paper: str = ""              # the paper's Table 2 row this scene is compared with
    derived_keys: dict = field(default_factory=dict)   # stage -> parameter -> the scene key
                                                       # (yarn.diameter) its value came from


@dataclass
class Pipeline:
    path: str
    default_scene: str
    build_dir: str
    scenes: dict[str, Scene]
    stage_tables: dict[str, dict]
    sweeps: dict[str, list[str]] = field(default_factory=dict)   # sweep -> its scenes

    @property
    def own_scenes(self) -> list[str]:
        """The scenes written in the file, without those sweeps expand into."""
        swept = {n for names in self.sweeps.values() for n in names}
        return [n for n in self.scenes if n not in swept]

    def scene(self, name: str | None) -> Scene:
        name = name or self.default_scene
        if name not in self.scenes:
            raise ConfigError(f"no scene named {name!r} (scenes: {', '.join(self.scenes)})",
                              path=self.path, element=f"scenes.{name}",
                              fix="pick one of the scenes in pipeline.toml or add it")
        return self.scenes[name]

    def stage_parameters(self, scene: Scene, stage: str, overrides: dict | None = None) -> dict:
        spec = registry.get(stage)
        params = spec.defaults()
        for source, table in ((f"{stage}", self.stage_tables.get(stage, {})),
                              (f"scenes.{scene.name}.{stage}", scene.stage_overrides.get(stage, {})),
                              ("--set", overrides or {})):
            params.update(spec.check_table(table, source, self.path))
        return params

    def parameter_keys(self, scene: Scene, stage: str, overrides: dict | None = None) -> dict:
        """name -> the dotted key the parameter's value came from (for messages): ``--set
        NAME``, ``scenes.<scene>.<stage>.NAME``, ``<stage>.NAME``, or ``<stage>.NAME`` too
        for a default (where a user would set it)."""
        keys = {}
        for name in registry.get(stage).defaults():
            if name in (overrides or {}):
                keys[name] = f"--set {name}"
            elif name in scene.derived_keys.get(stage, {}):
                keys[name] = scene.derived_keys[stage][name]
            elif name in scene.stage_overrides.get(stage, {}):
                keys[name] = f"scenes.{scene.name}.{stage}.{name}"
            else:
                keys[name] = f"{stage}.{name}"
        return keys

    @property
    def base(self) -> str:
        """The folder relative paths in pipeline.toml are taken from."""
        return os.path.dirname(os.path.abspath(self.path))


def check_stage_table(stage: str, table: dict, prefix: str, path: str) -> dict:
    """Type- and range-check one stage table against the stage's declaration."""
    return registry.get(stage).check_table(table, prefix, path)


def _stage_names_hint() -> str:
    return ", ".join(registry.stages())


def _check_stage_tables_installed(table: dict, allowed: set, prefix: str, path: str) -> None:
    """A table named like a stage that is not installed gets its own message (not 'unknown key')."""
    installed = registry.stages()
    for key, value in table.items():
        if key not in allowed and isinstance(value, dict):
            import difflib

            near = difflib.get_close_matches(key, list(installed) + sorted(allowed), n=2)
            raise ConfigError(f"no stage named {key!r} is installed", path=path,
                              element=f"key {prefix}{key}",
                              fix=(f"did you mean {' or '.join(near)}? " if near else "")
                              + f"installed stages: {_stage_names_hint()} (stitchmesh-stage --list)")


def _check_input(value, key: str, path: str, base: str):
    from stitchmesh.sources import generator_parameters
    from stitchmesh.numerics.generators import GENERATORS

    if isinstance(value, str):
        if not value:
            raise ConfigError("input path is empty", path=path, element=f"key {key}",
                              fix="name a mesh file or a generator table")
        check_make_safe_path(value, key, path)
        return os.path.normpath(os.path.join(base, value))
    expect(value, dict, key, path, "a mesh path or a table { generator = \"tube\", ... }")
    if "generator" not in value:
        raise ConfigError("an input table needs a generator name", path=path,
                          element=f"key {key}.generator",
                          fix=f"write generator = one of {', '.join(GENERATORS)}")
    name = value["generator"]
    if name not in GENERATORS:
        raise ConfigError(f"unknown generator {name!r}", path=path, element=f"key {key}.generator",
                          fix=f"use one of {', '.join(GENERATORS)}")
    defaults = generator_parameters(name)
    counts = [v for k, v in value.items() if k != "generator" and isinstance(v, int)
              and not isinstance(v, bool)]
    if any(c > MAX_GENERATOR_COUNT for c in counts) or math.prod(counts or [1]) > MAX_GENERATOR_FACES:
        raise ConfigError(f"the generator would make more than {MAX_GENERATOR_FACES} faces (or a "
                          f"count above {MAX_GENERATOR_COUNT})", path=path, element=f"key {key}",
                          fix="use smaller counts; the stitch size, not the input's resolution, "
                              "sets the number of stitches")
    params = {k: v for k, v in value.items() if k != "generator"}
    unknown_keys(params, defaults, key + ".", path)
    for k, v in params.items():
        default = defaults[k]
        if isinstance(default, int):
            expect(v, int, f"{key}.{k}", path, "an integer")
            if v < (3 if k == "segments" else 1):
                raise ConfigError(f"{k} = {v} is too small (minimum {3 if k == 'segments' else 1})",
                                  path=path, element=f"key {key}.{k}", fix="use a larger count")
        else:
            expect(v, (int, float), f"{key}.{k}", path, "a number")
            if not math.isfinite(v) or v <= 0:
                raise ConfigError(f"{k} = {v} must be a positive length", path=path,
                                  element=f"key {key}.{k}", fix="use a positive number")
    return {"generator": name, **params}


def _check_stages(stages, key: str, path: str) -> list[str]:
    """A scene's stage list: installed stages, in pipeline order, each reading what the stage
    before it writes (the first one the scene's input mesh)."""
    installed = registry.stages()
    expect(stages, list, key, path, "a list of stage names")
    if not stages:
        raise ConfigError("a scene needs at least one stage", path=path, element=f"key {key}",
                          fix=f"list stages from: {_stage_names_hint()}")
    for i, s in enumerate(stages):
        expect(s, str, f"{key}[{i}]", path, "a stage name")
        if s not in installed:
            import difflib

            near = difflib.get_close_matches(s, list(installed), n=2)
            raise ConfigError(f"no stage named {s!r} is installed", path=path,
                              element=f"key {key}[{i}]",
                              fix=(f"did you mean {' or '.join(near)}? " if near else "")
                              + f"installed stages: {_stage_names_hint()}")
    specs = [installed[s] for s in stages]
    for i, (a, b) in enumerate(zip(specs, specs[1:]), start=1):
        if b.order <= a.order:
            raise ConfigError(f"{b.name!r} comes before {a.name!r} in the pipeline, or is "
                              "listed twice", path=path, element=f"key {key}[{i}]",
                              fix=f"list stages in pipeline order: {' -> '.join(installed)}")
    previous = POLYGON_MESH
    for i, spec in enumerate(specs):
        if previous not in spec.reads:
            what = ("the scene's input mesh" if previous == POLYGON_MESH
                    else f"{stages[i - 1]!r}, which writes a {previous} file")
            raise ConfigError(f"stage {spec.name!r} reads {' or '.join(spec.reads)} files, but "
                              f"comes after {what}", path=path, element=f"key {key}[{i}]",
                              fix="put the stages that make its input before it"
                              + (" (scenes start with a stage that reads the input mesh, "
                                 "such as label)" if i == 0 else ""))
        previous = spec.writes
    return list(stages)


def _check_commands(commands, stages: list[str], key: str, path: str) -> dict:
    """stage -> command template; the template's {fields} must be ones the rules fill in."""
    expect(commands, dict, key, path, "a table { stage = \"command line\" }")
    unknown_keys(commands, stages, key + ".", path)
    for stage, template in commands.items():
        k = f"{key}.{stage}"
        expect(template, str, k, path, "a command line")
        if "\n" in template or "\r" in template:
            raise ConfigError("the command spans several lines", path=path, element=f"key {k}",
                              fix="write one command line (join commands with && or ;)")
        try:
            parsed = list(string.Formatter().parse(template))
        except ValueError as exc:
            raise ConfigError(f"not a command template: {exc}", path=path, element=f"key {k}",
                              fix="write {{ and }} for literal braces") from None
        if any(spec or conv for _, f, spec, conv in parsed if f is not None):
            raise ConfigError("a field has a format spec or conversion (such as {output:d} or "
                              "{input!r})", path=path, element=f"key {k}",
                              fix="write the fields bare: {input}, {output}, ...")
        fields = [f for _, f, _, _ in parsed if f is not None]
        for f in fields:
            if f not in COMMAND_FIELDS:
                raise ConfigError(f"unknown field {{{f}}} in the command", path=path,
                                  element=f"key {k}",
                                  fix="use " + ", ".join(f"{{{n}}} ({d})"
                                                         for n, d in COMMAND_FIELDS.items()))
        if "output" not in fields:
            raise ConfigError("the command does not name its output", path=path,
                              element=f"key {k}", fix="add {output} where the program takes "
                                                      "the file it writes")
    return dict(commands)


def _check_closeups(items, stages: list[str], outputs: list[str], key: str, path: str) -> list:
    """Close-up pictures: [{ stage, focus = "top", view = "top", zoom = 4, color = "shape" }]."""
    from stitchmesh.formats.schema import PICTURE_COLOURS as COLOURS

    expect(items, list, key, path, "a list of close-up tables")
    if items and "pictures" not in outputs:
        raise ConfigError("close-ups are pictures, but the scene has no pictures output",
                          path=path, element=f"key {key}", fix="add \"pictures\" to outputs")
    out = []
    for i, item in enumerate(items):
        k = f"{key}[{i}]"
        expect(item, dict, k, path,
               f"a table such as {{ stage = \"{stages[-1]}\", focus = \"top\" }}")
        unknown_keys(item, CLOSEUP_KEYS, k + ".", path)
        if item.get("stage") not in stages or not registry.get(item["stage"]).views:
            raise ConfigError(f"stage {item.get('stage')!r} is not one of the scene's stages",
                              path=path, element=f"key {k}.stage",
                              fix=f"name one of {', '.join(stages)}")
        c = {"stage": item["stage"], "focus": item.get("focus", "top"),
             "view": item.get("view", "top"), "zoom": item.get("zoom", 4.0),
             "color": item.get("color", "shape")}
        f = c["focus"]
        if isinstance(f, list):               # a point, in scene units
            if not is_point(f):
                raise ConfigError("focus must be top, bottom, cable or a point [x, y, z]",
                                  path=path, element=f"key {k}.focus",
                                  fix="write focus = [0.0, 0.04, -0.41]")
            c["focus"] = [float(x) for x in f]
        for name in ("focus", "view") if not isinstance(c["focus"], list) else ("view",):
            if c[name] not in CLOSEUP_KEYS[name]:
                raise ConfigError(f"{name} must be one of {', '.join(CLOSEUP_KEYS[name])}",
                                  path=path, element=f"key {k}.{name}", fix=f"write {name} = \"top\"")
        expect(c["zoom"], (int, float), f"{k}.zoom", path, "a number")
        if not 1.0 <= c["zoom"] <= 100.0:
            raise ConfigError(f"zoom = {c['zoom']} must lie in 1..100", path=path,
                              element=f"key {k}.zoom", fix="write zoom = 4")
        if c["color"] not in COLOURS:
            raise ConfigError(f"unknown color {c['color']!r}", path=path, element=f"key {k}.color",
                              fix=f"use one of {', '.join(COLOURS)}")
        if c["color"].startswith("yarn") and registry.get(c["stage"]).writes != YARN_MODEL:
            raise ConfigError(f"color {c['color']!r} draws yarns, which stage {c['stage']!r} does "
                              "not write", path=path, element=f"key {k}.color",
                              fix="use it with a stage that writes a yarn-model file "
                                  f"({_writers(YARN_MODEL)[0]})")
        out.append(c)
    return out


def _check_scene(name: str, table, path: str, base: str) -> Scene:
    key = f"scenes.{name}"
    expect(table, dict, key, path, "a table")
    installed = registry.stages()
    _check_stage_tables_installed(table, SCENE_KEYS | set(installed), key + ".", path)
    unknown_keys(table, SCENE_KEYS | set(installed), key + ".", path)
    if "input" not in table:
        raise ConfigError("a scene needs an input", path=path, element=f"key {key}.input",
                          fix="write input = \"mesh.obj\" or input = { generator = \"tube\" }")
    inp = _check_input(table["input"], f"{key}.input", path, base)
    units = table.get("units", "m")
    if units not in UNITS:
        raise ConfigError(f"unknown units {units!r}", path=path, element=f"key {key}.units",
                          fix=f"use one of {', '.join(UNITS)}")
    size = _stitch_size_from_gauge(table, key, path)
    if size is None:
        raise ConfigError("a scene needs a stitch_size (course width, wale height)", path=path,
                          element=f"key {key}.stitch_size", fix="write stitch_size = [0.006, 0.005]")
    if isinstance(size, (int, float)) and not isinstance(size, bool):
        size = [size, size]
    expect(size, list, f"{key}.stitch_size", path, "a number or [course width, wale height]")
    if len(size) != 2 or not all(isinstance(s, (int, float)) and not isinstance(s, bool) and
                                 math.isfinite(s) and s > 0 for s in size):
        raise ConfigError(f"stitch_size {size!r} must be two positive numbers", path=path,
                          element=f"key {key}.stitch_size", fix="write stitch_size = [0.006, 0.005]")
    default_stages = [s for s, spec in installed.items() if spec.default]
    stages = _check_stages(table.get("stages", default_stages), f"{key}.stages", path)
    outputs = table.get("outputs", ["vtk"])
    expect(outputs, list, f"{key}.outputs", path, "a list of outputs")
    for i, o in enumerate(outputs):
        if o not in OUTPUTS:
            raise ConfigError(f"unknown output {o!r}", path=path, element=f"key {key}.outputs[{i}]",
                              fix=f"outputs are {', '.join(OUTPUTS)}")
    if "checks" in outputs and not any(s in _writers(YARN_MODEL) for s in stages):
        raise ConfigError("the checks output checks yarns, and this scene makes none", path=path,
                          element=f"key {key}.outputs[{outputs.index('checks')}]",
                          fix="add the yarn stages to stages, or leave checks out")
    overrides = {stage: installed[stage].check_table(table[stage], f"{key}.{stage}", path)
                 for stage in installed if stage in table}
    derived = _yarn_parameters(table, (float(size[0]), float(size[1])), key, path)
    for stage, values in derived.items():
        overrides.setdefault(stage, {}).update(
            {name: value for name, (value, _) in values.items()})
    commands = _check_commands(table.get("commands", {}), stages, f"{key}.commands", path)
    desc = table.get("description", "")
    expect(desc, str, f"{key}.description", path, "a string")
    up = table.get("up", "y")
    if up not in UP_AXES:
        raise ConfigError(f"up must be one of {', '.join(UP_AXES)}", path=path,
                          element=f"key {key}.up", fix="write up = \"z\" for a z-up model")
    closeups = _check_closeups(table.get("closeups", []), stages, outputs, f"{key}.closeups", path)
    paper = table.get("paper", "")
    from stitchmesh.paper_table import TABLE2           # (data only; imports nothing back)

    if not isinstance(paper, str) or (paper and paper not in TABLE2):
        raise ConfigError(f"paper = {paper!r} is not a row of the paper's Table 2", path=path,
                          element=f"key {key}.paper",
                          fix="one of: " + ", ".join(f'"{r}"' for r in TABLE2))
    return Scene(name, inp, units, (float(size[0]), float(size[1])), stages, list(outputs),
                 desc, overrides, commands, up, closeups, paper,
                 {stage: {name: k for name, (_, k) in values.items()}
                  for stage, values in derived.items()})


def _positive(value, key: str, path: str, what: str, high: float | None = None) -> float:
    """``value`` as a float: a finite number > 0 (and <= ``high``), else ConfigError naming
    ``key``."""
    expect(value, (int, float), key, path, what)
    if not math.isfinite(value) or value <= 0 or (high is not None and value > high):
        bound = f" and at most {high:g}" if high is not None else ""
        raise ConfigError(f"{key.rsplit('.', 1)[-1]} = {value} must be a number above 0{bound}",
                          path=path, element=f"key {key}", fix=f"write {what}")
    return float(value)


def _stitch_size_from_gauge(table: dict, key: str, path: str):
    """The scene's stitch_size as written, or from its gauge table (``gauge = { stitches = 20,
    rows = 28, per = 0.1 }``: that many stitches and rows to ``per`` scene units) as [per /
    stitches, per / rows] (course width, wale height, scene units); None when neither is set."""
    if "gauge" not in table:
        return table.get("stitch_size", None)
    if "stitch_size" in table:
        raise ConfigError("a scene sets both gauge and stitch_size (the gauge gives the stitch "
                          "size)", path=path, element=f"keys {key}.gauge and {key}.stitch_size",
                          fix="remove one of them")
    gauge, gkey = table["gauge"], f"{key}.gauge"
    expect(gauge, dict, gkey, path, "a table { stitches = 20, rows = 28, per = 0.1 }")
    unknown_keys(gauge, GAUGE_KEYS, gkey + ".", path)
    for name in GAUGE_KEYS:
        if name not in gauge:
            raise ConfigError(f"a gauge needs {', '.join(GAUGE_KEYS)}", path=path,
                              element=f"key {gkey}.{name}",
                              fix="write gauge = { stitches = 20, rows = 28, per = 0.1 } (20 "
                                  "stitches and 28 rows to 10 cm in units = \"m\")")
    stitches = _positive(gauge["stitches"], f"{gkey}.stitches", path, "stitches = 20",
                         MAX_GAUGE_COUNT)
    rows = _positive(gauge["rows"], f"{gkey}.rows", path, "rows = 28", MAX_GAUGE_COUNT)
    per = _positive(gauge["per"], f"{gkey}.per", path, "per = 0.1 (10 cm in units = \"m\")")
    return [per / stitches, per / rows]


def _yarn_parameters(table: dict, size: tuple[float, float], key: str, path: str) -> dict:
    """The stage parameters the scene's ``yarn`` table sets: stage -> parameter -> (value,
    the scene key it came from). diameter (scene units) -> yarn-gen radius = diameter / 2;
    loop_length (scene units) -> yarn-relax loop_length. A scene that also sets the parameter
    in its own stage table is refused, naming both keys."""
    if "yarn" not in table:
        return {}
    yarn, ykey = table["yarn"], f"{key}.yarn"
    expect(yarn, dict, ykey, path, "a table { diameter = 0.0008, loop_length = 0.019 }")
    unknown_keys(yarn, YARN_KEYS, ykey + ".", path)
    values = {}
    if "diameter" in yarn:
        values["diameter"] = _positive(yarn["diameter"], f"{ykey}.diameter", path,
                                       "diameter = 0.0008 (scene units)", min(size))
    if "loop_length" in yarn:
        low, high = (f * max(size) for f in LOOP_PER_STITCH)
        length = _positive(yarn["loop_length"], f"{ykey}.loop_length", path,
                           f"loop_length = {3.8 * size[0]:.3g} (3.8 course widths)", None)
        if not low <= length <= high:
            raise ConfigError(f"loop_length = {length:g} is not {LOOP_PER_STITCH[0]:g} to "
                              f"{LOOP_PER_STITCH[1]:g} times the stitch's larger side "
                              f"({max(size):g}): no stitch of this size is made of such a loop",
                              path=path, element=f"key {ykey}.loop_length",
                              fix=f"write loop_length = {3.8 * size[0]:.3g} (Munden: 3.8 course "
                                  "widths), or stitch_size = [l / 3.8, l / 5.0]")
        values["loop_length"] = length
    out: dict = {}
    for name, value in values.items():
        stage, param, factor = _yarn_parameter(name, f"{ykey}.{name}", path)
        if param in table.get(stage, {}):
            raise ConfigError(f"{stage} {param} is set twice: by yarn.{name} and by the scene's "
                              f"[{stage}] table", path=path,
                              element=f"keys {ykey}.{name} and {key}.{stage}.{param}",
                              fix="remove one of them")
        registry.get(stage).check_table({param: value * factor}, f"{ykey}.{name}", path)
        out.setdefault(stage, {})[param] = (value * factor, f"{ykey}.{name}")
    return out


def _writers(kind: str) -> list[str]:
    """The installed stages that write files of ``kind``, in pipeline order."""
    return [name for name, spec in registry.stages().items() if spec.writes == kind]


def _yarn_parameter(name: str, key: str, path: str) -> tuple[str, str, float]:
    """(stage, parameter, factor): the installed stage parameter that the scene's yarn key
    ``name`` sets (its declaration's ``yarn``), to the key's value times ``factor``; a
    ConfigError naming ``key`` where no installed stage takes it."""
    for stage, spec in registry.stages().items():
        for p in spec.parameters:
            if p.yarn == name:
                return stage, p.name, p.yarn_factor
    raise ConfigError(f"no installed stage takes yarn.{name}", path=path, element=f"key {key}",
                      fix="install the stage that takes it, or remove the key")


def _check_names_distinct(names: list[str], path: str) -> None:
    """Scene names that differ only in - and _ (or in case) would share a workflow rule name
    (``scene_a_b``) or a folder on a case-blind disk: refused."""
    seen: dict[str, str] = {}
    for name in names:
        folded = name.replace("-", "_").lower()
        if folded in seen:
            raise ConfigError(f"scenes {seen[folded]!r} and {name!r} differ only in - and _ or "
                              "in case, which workflow rule names and some disks cannot tell "
                              "apart", path=path, element=f"key scenes.{name}",
                              fix="rename one of them")
        seen[folded] = name


def parse_pipeline(text: str, path: str) -> Pipeline:
    """Parse and validate pipeline.toml text; ``path`` is used for messages and relative paths."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", path=path,
                          fix="correct the syntax at the line and column given") from None
    installed = registry.stages()
    _check_stage_tables_installed(data, {"pipeline", "scenes", "sweeps"} | set(installed), "",
                                  path)
    unknown_keys(data, {"pipeline", "scenes", "sweeps"} | set(installed), "", path)
    head = data.get("pipeline", {})
    expect(head, dict, "pipeline", path, "a table")
    unknown_keys(head, {"default_scene", "build_dir"}, "pipeline.", path)
    scenes_table = data.get("scenes", {})
    expect(scenes_table, dict, "scenes", path, "a table of scenes")
    if not scenes_table:
        raise ConfigError("no scenes defined", path=path, element="key scenes",
                          fix="add a [scenes.<name>] table")
    base = os.path.dirname(os.path.abspath(path))
    sweeps: dict[str, list[str]] = {}
    if "sweeps" in data:
        scenes_table, sweeps = expand_sweeps(data["sweeps"], scenes_table, SCENE_KEYS,
                                             set(installed), path)
    scenes = {}
    for name, table in scenes_table.items():
        check_name(name, f"scenes.{name}", path)
        scenes[name] = _check_scene(name, table, path, base)
    _check_names_distinct(list(scenes), path)
    stage_tables = {stage: spec.check_table(data[stage], stage, path)
                    for stage, spec in installed.items() if stage in data}
    default = head.get("default_scene", next(iter(scenes)))
    expect(default, str, "pipeline.default_scene", path, "a scene name")
    if default not in scenes:
        raise ConfigError(f"default_scene {default!r} is not a scene", path=path,
                          element="key pipeline.default_scene",
                          fix=f"use one of {', '.join(scenes)}")
    build_dir = head.get("build_dir", "build")
    expect(build_dir, str, "pipeline.build_dir", path, "a folder path")
    return Pipeline(path, default, build_dir, scenes, stage_tables, sweeps)


def load_pipeline(path: str) -> Pipeline:
    if not os.path.isfile(path):
        raise ConfigError("configuration file not found", path=path,
                          fix="run from the project root or pass --config")
    with open(path, "rb") as fh:
        data = fh.read()
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = data[:exc.start]
        line, column = before.count(b"\n") + 1, exc.start - (before.rfind(b"\n") + 1) + 1
        raise ConfigError(f"byte 0x{data[exc.start]:02x} is not UTF-8 text", path=path,
                          element=f"line {line}, column {column}",
                          fix="save pipeline.toml as UTF-8") from None
    return parse_pipeline(text, path)


def parse_set_option(items: list[str], stage: str) -> dict:
    """``--set key=value`` overrides (TOML values) for one stage's parameters."""
    out = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set {item!r} needs KEY=VALUE", element="command line",
                              fix="write e.g. --set auto_flip=false")
        key, value = item.split("=", 1)
        try:
            out[key.strip()] = tomllib.loads(f"v = {value}")["v"]
        except tomllib.TOMLDecodeError:
            out[key.strip()] = value
    check_stage_table(stage, out, "--set", "command line")
    return out


def scene_settings(scene: Scene, spec: StageSpec) -> dict:
    """The scene-level settings a stage declares it reads (input, units, stitch_size)."""
    return {name: getattr(scene, name) for name in spec.scene_settings}


def stamp_text(pipeline: Pipeline, scene: Scene, stage: str) -> str:
    """What the stage's output depends on in pipeline.toml, as canonical JSON (stamp files):
    its resolved parameters, the scene settings it reads, and the scene's command for it."""
    spec = registry.get(stage)
    payload = {"stage": stage, "scene": scene.name,
               "parameters": pipeline.stage_parameters(scene, stage),
               "settings": scene_settings(scene, spec)}
    if stage in scene.commands:
        payload["command"] = scene.commands[stage]
    return json.dumps(payload, sort_keys=True, indent=1) + "\n"
