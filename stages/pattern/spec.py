"""The pattern stage's declaration (registered as ``pattern``): its parameters and the checks of
its edit list."""

from __future__ import annotations

import difflib

from stitchmesh.errors import ConfigError
from stitchmesh.makesafe import rule_path
from stitchmesh.stages.pattern.textformat import MAX_CABLE_SHIFT
from stitchmesh.stagespec import (Parameter, Picture, StageSpec, expect, is_index, is_point,
                                  unknown_keys)

REGION_KEYS = {"rows", "columns", "input_faces", "input_rows", "tag", "piece", "box"}
EDGE_KEYS = {"edge", "vertices"}
# allowed keys of each edit, besides "op"
EDIT_KEYS = {
    "pattern": {"pattern", "tiling", "repeats"} | REGION_KEYS,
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
CHOICES = {"tiling": ("full", "partial"), "over": ("rows", "columns"), "end": ("top", "bottom")}


def _fail(message: str, key: str, path: str, fix: str) -> None:
    raise ConfigError(message, path=path, element=f"key {key}", fix=fix)


def _index_list(value, key: str, path: str, what: str) -> None:
    if not (isinstance(value, list) and value and all(is_index(v) for v in value)):
        _fail(f"{what} must be a non-empty list of non-negative ids", key, path,
              "write e.g. [3, 4, 5]")


def _range(value, key: str, path: str) -> None:
    if not (isinstance(value, list) and len(value) == 2 and all(is_index(v) for v in value)
            and value[0] < value[1]):
        _fail("a range is [start, stop) with 0 <= start < stop", key, path,
              "write e.g. rows = [0, 12]")


def check_region(edit: dict, key: str, path: str) -> None:
    for name in ("rows", "columns", "input_rows"):
        if name in edit:
            _range(edit[name], f"{key}.{name}", path)
    if "input_faces" in edit:
        _index_list(edit["input_faces"], f"{key}.input_faces", path, "input_faces")
    if "tag" in edit:
        expect(edit["tag"], str, f"{key}.tag", path, "a tag name")
    if "box" in edit:
        box = edit["box"]
        ok = (isinstance(box, list) and len(box) == 2 and all(is_point(c) for c in box)
              and all(box[0][k] < box[1][k] for k in range(3)))
        if not ok:
            _fail("box must be [[x0, y0, z0], [x1, y1, z1]] with x0 < x1, y0 < y1, z0 < z1 "
                  "(scene units)", f"{key}.box", path,
                  "write e.g. box = [[-0.03, 0.1, 0.0], [0.03, 0.3, 0.2]]")
    if "piece" in edit and not is_index(edit["piece"]):
        _fail("piece must be a piece number (0, 1, ... in the order of their first face)",
              f"{key}.piece", path, "write piece = 0")


def _check_edge(edit: dict, key: str, path: str) -> None:
    if ("edge" in edit) == ("vertices" in edit):
        _fail("name the edge by exactly one of edge (its id) or vertices (its two end vertex "
              "ids)", key, path, "write e.g. edge = 12")
    if "edge" in edit and not is_index(edit["edge"]):
        _fail("edge must be a non-negative edge id", f"{key}.edge", path, "write edge = 12")
    if "vertices" in edit:
        vs = edit["vertices"]
        if not (isinstance(vs, list) and len(vs) == 2 and all(is_index(v) for v in vs)
                and vs[0] != vs[1]):
            _fail("vertices must be two different vertex ids", f"{key}.vertices", path,
                  "write vertices = [3, 7]")


def check_edit(edit, key: str, path: str) -> None:
    """One table of the edit list: a known op with its keys, of the right types."""
    expect(edit, dict, key, path, "a table such as { op = \"pattern\", pattern = \"rib-2x2\" }")
    op = edit.get("op")
    if op not in EDIT_KEYS:
        near = difflib.get_close_matches(str(op), list(EDIT_KEYS), n=2)
        _fail(f"unknown edit op {op!r}", f"{key}.op", path,
              f"use one of {', '.join(EDIT_KEYS)}"
              + (f" (did you mean {' or '.join(near)}?)" if near else ""))
    unknown_keys({k: v for k, v in edit.items() if k != "op"}, EDIT_KEYS[op], key + ".", path)
    for name in EDIT_REQUIRED.get(op, ()):
        if name not in edit:
            _fail(f"edit {op!r} needs {name}", f"{key}.{name}", path, f"add {name} = ...")
    if EDIT_KEYS[op] & EDGE_KEYS:
        _check_edge(edit, key, path)
    check_region(edit, key, path)
    for name in ("pattern", "type", "tiling", "over", "end"):
        if name in edit:
            expect(edit[name], str, f"{key}.{name}", path, "a string")
    if "pattern" in edit:        # a name or a path: either way a file the Make rules depend on
        rule_path(edit["pattern"], f"{key}.pattern", path)
    for name, choices in CHOICES.items():
        if edit.get(name, choices[0]) not in choices:
            _fail(f"{name} must be {' or '.join(repr(c) for c in choices)}", f"{key}.{name}",
                  path, f"write {name} = \"{choices[-1]}\"")
    if edit.get("by", 1) not in (1, -1) or isinstance(edit.get("by"), bool):
        _fail("by must be 1 or -1", f"{key}.by", path, "write by = 1")
    if "repeats" in edit and not (is_index(edit["repeats"]) and edit["repeats"] <= 64):
        _fail("repeats must be a whole number from 0 to 64", f"{key}.repeats", path,
              "write repeats = 0 (one period of a KnitSpeak *...* repeat) or 1 to 64 (whole "
              "rows with that many repeats)")
    if "period" in edit and not (is_index(edit["period"]) and edit["period"] >= 1):
        _fail("period must be a whole number >= 1", f"{key}.period", path, "write period = 2")
    if "types" in edit and not (isinstance(edit["types"], list) and edit["types"]
                                and all(isinstance(t, str) for t in edit["types"])):
        _fail("types must be a list of stitch-type names", f"{key}.types", path,
              "write types = [\"k\", \"p\"]")
    if "faces" in edit:
        _index_list(edit["faces"], f"{key}.faces", path, "faces")
    for name in ("face", "bottom", "top"):
        if name in edit and not is_index(edit[name]):
            _fail(f"{name} must be a non-negative whole number", f"{key}.{name}", path,
                  f"write {name} = 1")
    if op == "set_cable":
        edges = edit["edges"]
        if not (isinstance(edges, list) and edges and all(
                is_index(e) or (isinstance(e, list) and len(e) == 2 and all(is_index(v) for v in e))
                for e in edges)):
            _fail("edges must list edge ids or [v0, v1] vertex pairs", f"{key}.edges", path,
                  "write edges = [120, 121]")
        if not (isinstance(edit["shifts"], list)
                and all(isinstance(s, int) and not isinstance(s, bool)
                        and 0 < abs(s) <= MAX_CABLE_SHIFT for s in edit["shifts"])):
            _fail(f"shifts must be non-zero whole numbers of at most {MAX_CABLE_SHIFT} stitches",
                  f"{key}.shifts", path, "write shifts = [2, 2, -2, -2]")
        if not (isinstance(edit["orders"], list)
                and all(o in ("f", "b", 1, -1) and not isinstance(o, bool)
                        for o in edit["orders"])):
            _fail("orders are \"f\" (in front) or \"b\" (behind)", f"{key}.orders", path,
                  "write orders = [\"f\", \"f\", \"b\", \"b\"]")


def _check_edits(edits, key: str, path: str) -> None:
    expect(edits, list, key, path, "a list of edit tables")
    for i, edit in enumerate(edits):
        check_edit(edit, f"{key}[{i}]", path)


def _check_tags(tags, key: str, path: str) -> None:
    expect(tags, dict, key, path, "a table of named selections")
    for name, sel in tags.items():
        expect(sel, dict, f"{key}.{name}", path, "a table { input_faces = [...] }")
        unknown_keys(sel, {"input_faces", "input_rows"}, f"{key}.{name}.", path)
        check_region(sel, f"{key}.{name}", path)


def _depends(params: dict, base: str) -> list[str]:
    """The stitch-type files and the pattern files the edit list names."""
    from stitchmesh.catalog import catalog_files
    from stitchmesh.stages.pattern.library import pattern_files

    names = [e["pattern"] for e in params["edits"] if e.get("op") == "pattern"]
    return catalog_files() + pattern_files(names, params["pattern_dirs"], base)


STAGE = StageSpec(
    name="pattern",
    summary="stitch types, text patterns, cables and edits on a stitch mesh",
    paper="4.2, 4.5, 5.3",
    order=30,
    reads=("stitch-mesh",),
    writes="stitch-mesh",
    main="stitchmesh.stages.pattern.cli:main",
    command="stitchmesh-pattern",
    parameters=(
        Parameter("edits", [], "the ordered edit list: { op = \"pattern\", pattern = NAME "
                  "(or a .ks KnitSpeak file, with repeats = N), rows = [start, stop) }, alternate, set_type, set_cable, split_course, "
                  "collapse_course, add_wale, remove_wale, shift_wale (see pipeline.toml)",
                  check=_check_edits),
        Parameter("tags", {}, "named selections for regions, e.g. { cuff = { input_rows = "
                  "[0, 2] } }", check=_check_tags),
        Parameter("stitch_types", [], "extra stitch-type folders (TOML files, "
                  "stitch_types/README.md)", kind="folders"),
        Parameter("pattern_dirs", [], "extra pattern folders (*.pattern, *.ks, patterns/README.md)",
                  kind="folders"),
    ),
    views=("", "-edges", "-input"),
    pictures=(Picture("", "stitch_type", "iso,front", "stitch faces by stitch type, cable "
                                                       "edges drawn"),),
    depends=_depends,
)
