"""pipeline.toml: scenes and stage parameters, validated on load.

Every problem (unknown key, wrong type, impossible value) raises ConfigError naming the key by
its dotted path, e.g. ``scenes.tube.label.seeds[0].lowest``.

Stage parameters resolve as: the stage's defaults, then the top-level ``[<stage>]`` table, then
the scene's ``[scenes.<name>.<stage>]`` table, then ``--set`` overrides on the command line.
"""

from __future__ import annotations

import copy
import json
import math
import os
import tomllib
from dataclasses import dataclass, field

from stitchmesh.errors import ConfigError

STAGE_ORDER = ("label", "tessellate", "pattern", "mesh-relax", "yarn-gen", "yarn-relax")
AVAILABLE_STAGES = ("label", "tessellate", "pattern", "mesh-relax")
OUTPUTS = ("vtk",)
UNITS = ("m", "cm", "mm", "in", "unitless")

LABEL_DEFAULTS: dict = {
    "seeds": [{"lowest": "y"}],
    "corner_angle": 50.0,
    "pair_triangles": True,
    "auto_flip": True,
    "flip_rows": [],
    "labels_file": "",
}
TESSELLATE_DEFAULTS: dict = {
    "overrides": [],
    "seams": [],
    "max_faces": 5_000_000,
}
PATTERN_DEFAULTS: dict = {
    "edits": [],
    "tags": {},
    "stitch_types": [],
    "pattern_dirs": [],
}
MESH_RELAX_DEFAULTS: dict = {
    "levels": 3,
    "alpha": 0.9,
    "aspect": 1.0,
    "rest_lengths": [],
    "kappa_stretch": 2.0,
    "kappa_shear": 0.2,
    "kappa_wale": 2.0,
    "step": 10.0,
    "cg_tolerance": 0.5,
    "cg_max_iterations": 100,
    "tolerance": 1e-3,
    "max_steps": 300,
    "stop_on": "shape",
    "constrained": True,
    "history": True,
}
STAGE_DEFAULTS = {"label": LABEL_DEFAULTS, "tessellate": TESSELLATE_DEFAULTS,
                  "pattern": PATTERN_DEFAULTS, "mesh-relax": MESH_RELAX_DEFAULTS}
REGION_KEYS = {"rows", "columns", "input_faces", "input_rows", "tag"}
EDGE_KEYS = {"edge", "vertices"}
# allowed keys of each edit of [pattern] edits, besides "op"
EDIT_KEYS = {
    "pattern": {"pattern", "tiling"} | REGION_KEYS,
    "alternate": {"types", "over", "period"} | REGION_KEYS,
    "set_type": {"faces", "type"},
    "set_cable": {"edges", "shifts", "orders"},
    "split_course": EDGE_KEYS | {"types"},
    "collapse_course": EDGE_KEYS | {"types"},
    "add_wale": {"face", "bottom", "top", "types"},
    "remove_wale": EDGE_KEYS | {"type"},
    "shift_wale": EDGE_KEYS | {"end", "by", "types"},
}
EDIT_REQUIRED = {"pattern": {"pattern"}, "alternate": {"types"}, "set_type": {"faces", "type"},
                 "set_cable": {"edges", "shifts", "orders"}, "add_wale": {"face", "bottom", "top"}}
SEED_KEYS = {"lowest", "point", "vertices", "extent", "per_piece"}
AXES = ("x", "y", "z", "-x", "-y", "-z")
SCENE_KEYS = {"description", "input", "units", "stitch_size", "stages", "outputs"}


@dataclass
class Scene:
    """A resolved scene. input: a path (absolute) or {"generator": name, ...parameters}."""

    name: str
    input: str | dict
    units: str
    stitch_size: tuple[float, float]
    stages: list[str]
    outputs: list[str]
    description: str = ""
    stage_overrides: dict = field(default_factory=dict)


@dataclass
class Pipeline:
    path: str
    default_scene: str
    build_dir: str
    scenes: dict[str, Scene]
    stage_tables: dict[str, dict]

    def scene(self, name: str | None) -> Scene:
        name = name or self.default_scene
        if name not in self.scenes:
            raise ConfigError(f"no scene named {name!r} (scenes: {', '.join(self.scenes)})",
                              path=self.path, element=f"scenes.{name}",
                              fix="pick one of the scenes in pipeline.toml or add it")
        return self.scenes[name]

    def stage_parameters(self, scene: Scene, stage: str, overrides: dict | None = None) -> dict:
        params = copy.deepcopy(STAGE_DEFAULTS[stage])
        for source, table in ((f"{stage}", self.stage_tables.get(stage, {})),
                              (f"scenes.{scene.name}.{stage}", scene.stage_overrides.get(stage, {})),
                              ("--set", overrides or {})):
            params.update(check_stage_table(stage, table, source, self.path))
        return params


def _type_name(value) -> str:
    return type(value).__name__


def _expect(value, types, key: str, path: str, what: str):
    if isinstance(value, bool) and bool not in (types if isinstance(types, tuple) else (types,)):
        raise ConfigError(f"expected {what}, got a boolean", path=path, element=f"key {key}",
                          fix=f"write {what}")
    if not isinstance(value, types):
        raise ConfigError(f"expected {what}, got {_type_name(value)} {value!r}", path=path,
                          element=f"key {key}", fix=f"write {what}")
    return value


def _unknown(table: dict, allowed, prefix: str, path: str) -> None:
    for key in table:
        if key not in allowed:
            import difflib

            near = difflib.get_close_matches(key, list(allowed), n=3)
            hint = f"did you mean {', '.join(near)}?" if near else f"allowed: {', '.join(sorted(allowed))}"
            raise ConfigError("unknown key", path=path, element=f"key {prefix}{key}",
                              fix=f"remove it or correct the spelling ({hint})")


def check_seed(seed, key: str, path: str) -> dict:
    _expect(seed, dict, key, path, "a table such as { lowest = \"y\" }")
    _unknown(seed, SEED_KEYS, key + ".", path)
    kinds = [k for k in ("lowest", "point", "vertices") if k in seed]
    if len(kinds) != 1:
        raise ConfigError("a seed needs exactly one of lowest, point or vertices", path=path,
                          element=f"key {key}", fix="write e.g. { lowest = \"y\" }")
    if "lowest" in seed and seed["lowest"] not in AXES:
        raise ConfigError(f"lowest must be one of {', '.join(AXES)}", path=path,
                          element=f"key {key}.lowest", fix="write lowest = \"y\"")
    if "point" in seed:
        p = _expect(seed["point"], list, f"{key}.point", path, "a list of three numbers")
        if len(p) != 3 or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                  and math.isfinite(x) for x in p):
            raise ConfigError("point must be three finite numbers", path=path,
                              element=f"key {key}.point", fix="write point = [x, y, z]")
    if "vertices" in seed:
        vs = _expect(seed["vertices"], list, f"{key}.vertices", path, "a list of vertex ids")
        if len(vs) < 2 or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in vs):
            raise ConfigError("vertices must list at least two non-negative vertex ids", path=path,
                              element=f"key {key}.vertices", fix="write vertices = [0, 1, 2]")
    if "extent" in seed and seed["extent"] not in ("side", "loop"):
        raise ConfigError("extent must be \"side\" or \"loop\"", path=path,
                          element=f"key {key}.extent", fix="write extent = \"side\"")
    if "per_piece" in seed:
        _expect(seed["per_piece"], bool, f"{key}.per_piece", path, "true or false")
    return seed


def check_stage_table(stage: str, table: dict, prefix: str, path: str) -> dict:
    """Type- and range-check one stage table; returns it unchanged."""
    defaults = STAGE_DEFAULTS[stage]
    _expect(table, dict, prefix, path, "a table")
    _unknown(table, defaults, prefix + "." if prefix else "", path)
    key = (prefix + ".") if prefix else ""
    if stage == "label":
        if "seeds" in table:
            seeds = _expect(table["seeds"], list, key + "seeds", path, "a list of seed tables")
            if not seeds:
                raise ConfigError("at least one seed is needed", path=path,
                                  element=f"key {key}seeds", fix="write seeds = [{ lowest = \"y\" }]")
            for i, s in enumerate(seeds):
                check_seed(s, f"{key}seeds[{i}]", path)
        if "corner_angle" in table:
            a = _expect(table["corner_angle"], (int, float), key + "corner_angle", path,
                        "a number of degrees")
            if not 0 < a < 180:
                raise ConfigError(f"corner_angle {a} must lie strictly between 0 and 180 degrees",
                                  path=path, element=f"key {key}corner_angle",
                                  fix="write e.g. corner_angle = 50")
        for name in ("pair_triangles", "auto_flip"):
            if name in table:
                _expect(table[name], bool, key + name, path, "true or false")
        if "flip_rows" in table:
            rows = _expect(table["flip_rows"], list, key + "flip_rows", path, "a list of row ids")
            if not all(isinstance(r, int) and not isinstance(r, bool) and r >= 0 for r in rows):
                raise ConfigError("flip_rows must list non-negative row ids", path=path,
                                  element=f"key {key}flip_rows", fix="write flip_rows = [3, 4]")
        if "labels_file" in table:
            _expect(table["labels_file"], str, key + "labels_file", path, "a file path")
    if stage == "tessellate":
        for name, needs_n in (("overrides", True), ("seams", False)):
            if name in table:
                items = _expect(table[name], list, key + name, path, "a list of edge tables")
                for i, item in enumerate(items):
                    check_edge_item(item, f"{key}{name}[{i}]", path, needs_n)
        if "max_faces" in table:
            n = _expect(table["max_faces"], int, key + "max_faces", path, "a whole number")
            if n < 1:
                raise ConfigError(f"max_faces = {n} must be at least 1", path=path,
                                  element=f"key {key}max_faces", fix="write max_faces = 5000000")
    if stage == "mesh-relax":
        _check_relax(table, key, path)
    if stage == "pattern":
        if "edits" in table:
            edits = _expect(table["edits"], list, key + "edits", path, "a list of edit tables")
            for i, edit in enumerate(edits):
                check_edit(edit, f"{key}edits[{i}]", path)
        if "tags" in table:
            tags = _expect(table["tags"], dict, key + "tags", path, "a table of named selections")
            for name, sel in tags.items():
                _expect(sel, dict, f"{key}tags.{name}", path, "a table { input_faces = [...] }")
                _unknown(sel, {"input_faces", "input_rows"}, f"{key}tags.{name}.", path)
                _check_region(sel, f"{key}tags.{name}", path)
        for name in ("stitch_types", "pattern_dirs"):
            if name in table:
                items = _expect(table[name], list, key + name, path, "a list of folders")
                if not all(isinstance(x, str) and x for x in items):
                    raise ConfigError(f"{name} must list folder paths", path=path,
                                      element=f"key {key}{name}", fix=f"write {name} = [\"mine\"]")
    return table


# name: (lowest allowed, lowest is exclusive, highest or None)
RELAX_RANGES = {"alpha": (0.0, True, 1.0), "aspect": (0.0, True, None),
                "kappa_stretch": (0.0, True, None), "kappa_shear": (0.0, False, None),
                "kappa_wale": (0.0, False, None), "step": (0.0, True, None),
                "cg_tolerance": (0.0, True, 1.0), "tolerance": (0.0, True, None)}


def _check_relax(table: dict, key: str, path: str) -> None:
    for name, (lo, open_lo, hi) in RELAX_RANGES.items():
        if name in table:
            v = _expect(table[name], (int, float), key + name, path, "a number")
            if not math.isfinite(v) or (v <= lo if open_lo else v < lo) or (hi is not None and v > hi):
                bound = f"{'>' if open_lo else '>='} {lo}" + (f" and <= {hi}" if hi is not None else "")
                raise ConfigError(f"{name} = {v} must be {bound}", path=path,
                                  element=f"key {key}{name}", fix=f"write e.g. {name} = "
                                  f"{MESH_RELAX_DEFAULTS[name]}")
    for name, lo, hi in (("levels", 1, 6), ("cg_max_iterations", 1, 100000),
                         ("max_steps", 1, 1000000)):
        if name in table:
            v = _expect(table[name], int, key + name, path, "a whole number")
            if not lo <= v <= hi:
                raise ConfigError(f"{name} = {v} must lie in {lo}..{hi}", path=path,
                                  element=f"key {key}{name}", fix=f"write {name} = "
                                  f"{MESH_RELAX_DEFAULTS[name]}")
    for name in ("constrained", "history"):
        if name in table:
            _expect(table[name], bool, key + name, path, "true or false")
    if "stop_on" in table and table["stop_on"] not in ("shape", "motion"):
        raise ConfigError("stop_on must be \"shape\" or \"motion\"", path=path,
                          element=f"key {key}stop_on", fix="write stop_on = \"shape\"")
    if "rest_lengths" in table:
        r = _expect(table["rest_lengths"], list, key + "rest_lengths", path,
                    "[] or [course, wale] in scene units")
        if r and not (len(r) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                          and math.isfinite(x) and x > 0 for x in r)):
            raise ConfigError("rest_lengths must be [] or two positive lengths", path=path,
                              element=f"key {key}rest_lengths", fix="write rest_lengths = []")


def _index_list(value, key: str, path: str, what: str) -> list:
    if not (isinstance(value, list) and value and all(_is_index(v) for v in value)):
        raise ConfigError(f"{what} must be a non-empty list of non-negative ids", path=path,
                          element=f"key {key}", fix="write e.g. [3, 4, 5]")
    return value


def _range(value, key: str, path: str) -> None:
    if not (isinstance(value, list) and len(value) == 2 and all(_is_index(v) for v in value)
            and value[0] < value[1]):
        raise ConfigError("a range is [start, stop) with 0 <= start < stop", path=path,
                          element=f"key {key}", fix="write e.g. rows = [0, 12]")


def _check_region(edit: dict, key: str, path: str) -> None:
    for name in ("rows", "columns", "input_rows"):
        if name in edit:
            _range(edit[name], f"{key}.{name}", path)
    if "input_faces" in edit:
        _index_list(edit["input_faces"], f"{key}.input_faces", path, "input_faces")
    if "tag" in edit:
        _expect(edit["tag"], str, f"{key}.tag", path, "a tag name")


def check_edit(edit, key: str, path: str) -> dict:
    """One table of [pattern] edits: a known op with its keys, of the right types."""
    _expect(edit, dict, key, path, "a table such as { op = \"pattern\", pattern = \"rib-2x2\" }")
    op = edit.get("op")
    if op not in EDIT_KEYS:
        import difflib

        near = difflib.get_close_matches(str(op), list(EDIT_KEYS), n=2)
        raise ConfigError(f"unknown edit op {op!r}", path=path, element=f"key {key}.op",
                          fix=f"use one of {', '.join(EDIT_KEYS)}"
                              + (f" (did you mean {' or '.join(near)}?)" if near else ""))
    _unknown({k: v for k, v in edit.items() if k != "op"}, EDIT_KEYS[op], key + ".", path)
    for name in EDIT_REQUIRED.get(op, ()):
        if name not in edit:
            raise ConfigError(f"edit {op!r} needs {name}", path=path, element=f"key {key}.{name}",
                              fix=f"add {name} = ...")
    if EDIT_KEYS[op] & EDGE_KEYS:
        check_edge_item({k: edit[k] for k in EDGE_KEYS if k in edit}, key, path, needs_n=False)
    _check_region(edit, key, path)
    for name in ("pattern", "type", "tiling", "over", "end"):
        if name in edit:
            _expect(edit[name], str, f"{key}.{name}", path, "a string")
    if edit.get("tiling", "full") not in ("full", "partial"):
        raise ConfigError("tiling must be \"full\" or \"partial\"", path=path,
                          element=f"key {key}.tiling", fix="write tiling = \"partial\"")
    if edit.get("over", "rows") not in ("rows", "columns"):
        raise ConfigError("over must be \"rows\" or \"columns\"", path=path,
                          element=f"key {key}.over", fix="write over = \"columns\"")
    if edit.get("end", "top") not in ("top", "bottom"):
        raise ConfigError("end must be \"top\" or \"bottom\"", path=path,
                          element=f"key {key}.end", fix="write end = \"top\"")
    if edit.get("by", 1) not in (1, -1):
        raise ConfigError("by must be 1 or -1", path=path, element=f"key {key}.by", fix="write by = 1")
    if "period" in edit and not (_is_index(edit["period"]) and edit["period"] >= 1):
        raise ConfigError("period must be a whole number >= 1", path=path,
                          element=f"key {key}.period", fix="write period = 2")
    for name in ("types",):
        if name in edit and not (isinstance(edit[name], list) and edit[name]
                                 and all(isinstance(t, str) for t in edit[name])):
            raise ConfigError("types must be a list of stitch-type names", path=path,
                              element=f"key {key}.{name}", fix="write types = [\"k\", \"p\"]")
    if "faces" in edit:
        _index_list(edit["faces"], f"{key}.faces", path, "faces")
    for name in ("face", "bottom", "top"):
        if name in edit and not _is_index(edit[name]):
            raise ConfigError(f"{name} must be a non-negative whole number", path=path,
                              element=f"key {key}.{name}", fix=f"write {name} = 1")
    if op == "set_cable":
        edges = edit["edges"]
        if not (isinstance(edges, list) and edges and all(
                _is_index(e) or (isinstance(e, list) and len(e) == 2 and all(_is_index(v) for v in e))
                for e in edges)):
            raise ConfigError("edges must list edge ids or [v0, v1] vertex pairs", path=path,
                              element=f"key {key}.edges", fix="write edges = [120, 121]")
        if not all(isinstance(s, int) and not isinstance(s, bool) for s in edit["shifts"]):
            raise ConfigError("shifts must be whole numbers", path=path,
                              element=f"key {key}.shifts", fix="write shifts = [2, 2, -2, -2]")
        if not all(o in ("f", "b", 1, -1) for o in edit["orders"]):
            raise ConfigError("orders are \"f\" (in front) or \"b\" (behind)", path=path,
                              element=f"key {key}.orders", fix="write orders = [\"f\", \"f\", \"b\", \"b\"]")
    return edit


def _is_index(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def check_edge_item(item, key: str, path: str, needs_n: bool) -> dict:
    """{edge = id} or {vertices = [a, b]}, with n = count when ``needs_n``."""
    example = "{ edge = 12, n = 4 }" if needs_n else "{ edge = 12 }"
    _expect(item, dict, key, path, f"a table such as {example}")
    _unknown(item, {"edge", "vertices", "n"} if needs_n else EDGE_KEYS, key + ".", path)
    if ("edge" in item) == ("vertices" in item):
        raise ConfigError("name the edge by exactly one of edge (its id) or vertices (its two "
                          "end vertex ids)", path=path, element=f"key {key}",
                          fix=f"write e.g. {example}")
    if "edge" in item and not _is_index(item["edge"]):
        raise ConfigError("edge must be a non-negative edge id", path=path,
                          element=f"key {key}.edge", fix=f"write e.g. {example}")
    if "vertices" in item:
        vs = item["vertices"]
        if not (isinstance(vs, list) and len(vs) == 2 and all(_is_index(v) for v in vs)
                and vs[0] != vs[1]):
            raise ConfigError("vertices must be two different vertex ids", path=path,
                              element=f"key {key}.vertices", fix="write vertices = [3, 7]")
    if needs_n:
        if "n" not in item:
            raise ConfigError("an override needs n, the number of stitch edges", path=path,
                              element=f"key {key}.n", fix=f"write e.g. {example}")
        if not (isinstance(item["n"], int) and not isinstance(item["n"], bool)
                and 1 <= item["n"] <= 100_000):
            raise ConfigError(f"n = {item['n']!r} must be a whole number from 1 to 100000",
                              path=path, element=f"key {key}.n", fix="write e.g. n = 4")
    return item


def _check_input(value, key: str, path: str, base: str):
    from stitchmesh.sources import generator_parameters
    from stitchmesh.numerics.generators import GENERATORS

    if isinstance(value, str):
        if not value:
            raise ConfigError("input path is empty", path=path, element=f"key {key}",
                              fix="name a mesh file or a generator table")
        return os.path.normpath(os.path.join(base, value))
    _expect(value, dict, key, path, "a mesh path or a table { generator = \"tube\", ... }")
    if "generator" not in value:
        raise ConfigError("an input table needs a generator name", path=path,
                          element=f"key {key}.generator",
                          fix=f"write generator = one of {', '.join(GENERATORS)}")
    name = value["generator"]
    if name not in GENERATORS:
        raise ConfigError(f"unknown generator {name!r}", path=path, element=f"key {key}.generator",
                          fix=f"use one of {', '.join(GENERATORS)}")
    defaults = generator_parameters(name)
    params = {k: v for k, v in value.items() if k != "generator"}
    _unknown(params, defaults, key + ".", path)
    for k, v in params.items():
        default = defaults[k]
        if isinstance(default, int):
            _expect(v, int, f"{key}.{k}", path, "an integer")
            if v < (3 if k == "segments" else 1):
                raise ConfigError(f"{k} = {v} is too small (minimum {3 if k == 'segments' else 1})",
                                  path=path, element=f"key {key}.{k}", fix="use a larger count")
        else:
            _expect(v, (int, float), f"{key}.{k}", path, "a number")
            if not math.isfinite(v) or v <= 0:
                raise ConfigError(f"{k} = {v} must be a positive length", path=path,
                                  element=f"key {key}.{k}", fix="use a positive number")
    return {"generator": name, **params}


def _check_scene(name: str, table, path: str, base: str) -> Scene:
    key = f"scenes.{name}"
    _expect(table, dict, key, path, "a table")
    allowed = SCENE_KEYS | set(STAGE_ORDER)
    _unknown(table, allowed, key + ".", path)
    if "input" not in table:
        raise ConfigError("a scene needs an input", path=path, element=f"key {key}.input",
                          fix="write input = \"mesh.obj\" or input = { generator = \"tube\" }")
    inp = _check_input(table["input"], f"{key}.input", path, base)
    units = table.get("units", "m")
    if units not in UNITS:
        raise ConfigError(f"unknown units {units!r}", path=path, element=f"key {key}.units",
                          fix=f"use one of {', '.join(UNITS)}")
    size = table.get("stitch_size", None)
    if size is None:
        raise ConfigError("a scene needs a stitch_size (course width, wale height)", path=path,
                          element=f"key {key}.stitch_size", fix="write stitch_size = [0.006, 0.005]")
    if isinstance(size, (int, float)) and not isinstance(size, bool):
        size = [size, size]
    _expect(size, list, f"{key}.stitch_size", path, "a number or [course width, wale height]")
    if len(size) != 2 or not all(isinstance(s, (int, float)) and not isinstance(s, bool) and
                                 math.isfinite(s) and s > 0 for s in size):
        raise ConfigError(f"stitch_size {size!r} must be two positive numbers", path=path,
                          element=f"key {key}.stitch_size", fix="write stitch_size = [0.006, 0.005]")
    stages = table.get("stages", list(AVAILABLE_STAGES))
    _expect(stages, list, f"{key}.stages", path, "a list of stage names")
    for i, s in enumerate(stages):
        if s not in STAGE_ORDER:
            raise ConfigError(f"unknown stage {s!r}", path=path, element=f"key {key}.stages[{i}]",
                              fix=f"stages are {', '.join(STAGE_ORDER)}")
        if s not in AVAILABLE_STAGES:
            raise ConfigError(f"stage {s!r} is not available in this version", path=path,
                              element=f"key {key}.stages[{i}]",
                              fix=f"available stages: {', '.join(AVAILABLE_STAGES)}")
    order = [STAGE_ORDER.index(s) for s in stages]
    if order != sorted(set(order)) or not stages or stages[0] != "label":
        raise ConfigError("stages must start with label and follow the pipeline order "
                          f"({' -> '.join(STAGE_ORDER)}) without repeats", path=path,
                          element=f"key {key}.stages", fix="reorder the list")
    outputs = table.get("outputs", list(OUTPUTS))
    _expect(outputs, list, f"{key}.outputs", path, "a list of outputs")
    for i, o in enumerate(outputs):
        if o not in OUTPUTS:
            raise ConfigError(f"unknown output {o!r}", path=path, element=f"key {key}.outputs[{i}]",
                              fix=f"outputs are {', '.join(OUTPUTS)}")
    overrides = {}
    for stage in STAGE_ORDER:
        if stage in table:
            if stage not in AVAILABLE_STAGES:
                raise ConfigError(f"stage {stage!r} is not available in this version", path=path,
                                  element=f"key {key}.{stage}", fix="remove the table")
            overrides[stage] = check_stage_table(stage, table[stage], f"{key}.{stage}", path)
    desc = table.get("description", "")
    _expect(desc, str, f"{key}.description", path, "a string")
    return Scene(name, inp, units, (float(size[0]), float(size[1])), list(stages), list(outputs),
                 desc, overrides)


def parse_pipeline(text: str, path: str) -> Pipeline:
    """Parse and validate pipeline.toml text; ``path`` is used for messages and relative paths."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML: {exc}", path=path,
                          fix="correct the syntax at the line and column given") from None
    allowed = {"pipeline", "scenes"} | set(STAGE_ORDER)
    _unknown(data, allowed, "", path)
    head = data.get("pipeline", {})
    _expect(head, dict, "pipeline", path, "a table")
    _unknown(head, {"default_scene", "build_dir"}, "pipeline.", path)
    scenes_table = data.get("scenes", {})
    _expect(scenes_table, dict, "scenes", path, "a table of scenes")
    if not scenes_table:
        raise ConfigError("no scenes defined", path=path, element="key scenes",
                          fix="add a [scenes.<name>] table")
    base = os.path.dirname(os.path.abspath(path))
    scenes = {}
    for name, table in scenes_table.items():
        if not name.replace("-", "").replace("_", "").isalnum():
            raise ConfigError("scene names may hold letters, digits, - and _ only", path=path,
                              element=f"key scenes.{name}", fix="rename the scene")
        scenes[name] = _check_scene(name, table, path, base)
    stage_tables = {}
    for stage in STAGE_ORDER:
        if stage in data:
            if stage not in AVAILABLE_STAGES:
                raise ConfigError(f"stage {stage!r} is not available in this version", path=path,
                                  element=f"key {stage}", fix="remove the table")
            stage_tables[stage] = check_stage_table(stage, data[stage], stage, path)
    default = head.get("default_scene", next(iter(scenes)))
    _expect(default, str, "pipeline.default_scene", path, "a scene name")
    if default not in scenes:
        raise ConfigError(f"default_scene {default!r} is not a scene", path=path,
                          element="key pipeline.default_scene",
                          fix=f"use one of {', '.join(scenes)}")
    build_dir = head.get("build_dir", "build")
    _expect(build_dir, str, "pipeline.build_dir", path, "a folder path")
    return Pipeline(path, default, build_dir, scenes, stage_tables)


def load_pipeline(path: str) -> Pipeline:
    if not os.path.isfile(path):
        raise ConfigError("configuration file not found", path=path,
                          fix="run from the project root or pass --config")
    with open(path, "rb") as fh:
        return parse_pipeline(fh.read().decode("utf-8"), path)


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


def stamp_text(pipeline: Pipeline, scene: Scene, stage: str) -> str:
    """What the stage's output depends on in pipeline.toml, as canonical JSON (stamp files)."""
    payload = {"stage": stage, "parameters": pipeline.stage_parameters(scene, stage),
               "input": scene.input, "units": scene.units, "stitch_size": scene.stitch_size}
    return json.dumps(payload, sort_keys=True, indent=1) + "\n"
