"""The stitch-type registry: every stitch type a face may have (paper 4.2, Table 1).

Stitch types come from TOML files, one per type or family (``[[stitch]]`` tables: name, bottom
and top course-edge counts or a list of shapes, actions, stack, colour, description, yarn), read
in this order, later definitions of a name replacing earlier ones:

1. the built-in catalog, ``stitch_types/`` (installed as the data package
   ``stitchmesh.stitch_types``);
2. folders named by installed packages through the entry-point group ``stitchmesh.stitch_types``
   (the entry point loads to a folder path, or to a callable returning one or a list of them);
3. folders in the environment variable ``STITCHMESH_STITCH_TYPES`` (``os.pathsep``-separated);
4. folders passed by the caller (the pattern stage's ``stitch_types`` parameter).

A user adds a stitch type by dropping a TOML file into such a folder; no code changes.

Twisted variants (paper 4.2: the top connections of k, p and y twisted clockwise, +1, or
counterclockwise, -1) are derived, not listed: ``k_1``, ``y_-1``, ``k_1y``, ``d12k_-1`` are the
types ``k``, ``y``, ``ky``, ``d12k`` with a twist subscript after an action letter. The
subscript notation (the paper writes k_1 y and y_{-1}) keeps ``k2`` free to mean "k twice".
"""

from __future__ import annotations

import difflib
import os
import re
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from importlib.metadata import entry_points

import numpy as np

from stitchmesh.errors import ConfigError

KINDS = ("face", "cable-face")
ENTRY_POINT_GROUP = "stitchmesh.stitch_types"
ENV_VAR = "STITCHMESH_STITCH_TYPES"
KEYS = {"name", "bottom", "top", "shapes", "actions", "stack", "colour", "description", "yarn",
        "kind"}
_HEX = re.compile(r"#[0-9a-fA-F]{6}")
_TWISTED = re.compile(r"(d\d+)?((?:[kpy](?:_-?1)?)+)")


@dataclass(frozen=True)
class StitchType:
    """name; shapes: the (bottom, top) course-edge counts it fits; actions: k/p/y of its top loops
    (empty when it has none); twists: +1/-1/0 per action; stack: stacking order of the loops below
    (decreases); colour: "#rrggbb"; yarn: the yarn model (filled in by yarn-gen's catalog)."""

    name: str
    shapes: tuple[tuple[int, int], ...]
    colour: str
    actions: str = ""
    twists: tuple[int, ...] = ()
    stack: tuple[int, ...] = ()
    kind: str = "face"
    description: str = ""
    yarn: dict = field(default_factory=dict, hash=False, compare=False)
    source: str = ""

    def fits(self, bottom: int, top: int) -> bool:
        return (bottom, top) in self.shapes

    @property
    def is_purl(self) -> bool:
        return "p" in self.actions and "k" not in self.actions

    def rgb(self) -> tuple[int, int, int]:
        return tuple(int(self.colour[i:i + 2], 16) for i in (1, 3, 5))


def _fail(message: str, path: str, element: str, fix: str) -> None:
    raise ConfigError(message, path=path, element=element, fix=fix)


def _parse_entry(item: dict, path: str, where: str) -> StitchType:
    if not isinstance(item, dict):
        _fail("a stitch entry must be a table", path, where, "write [[stitch]] tables")
    for key in item:
        if key not in KEYS:
            near = difflib.get_close_matches(key, sorted(KEYS), n=2)
            _fail(f"unknown key {key!r}", path, f"{where}.{key}",
                  f"remove it{' or write ' + ' / '.join(near) if near else ''}")
    name = item.get("name")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z][A-Za-z0-9+\-]*", name):
        _fail(f"name {name!r} must start with a letter and hold letters, digits, + and - only",
              path, f"{where}.name", "write e.g. name = \"k\"")
    where = f"{where} ({name})"
    if "shapes" in item:
        shapes = item["shapes"]
        if not (isinstance(shapes, list) and all(isinstance(s, list) and len(s) == 2 and
                                                 all(isinstance(x, int) and 0 <= x <= 3 for x in s)
                                                 for s in shapes)):
            _fail("shapes must be a list of [bottom, top] pairs of counts 0..3", path,
                  f"{where}.shapes", "write shapes = [[1, 1], [0, 1]]")
        shapes = tuple((int(a), int(b)) for a, b in shapes)
    else:
        b, t = item.get("bottom"), item.get("top")
        if not all(isinstance(x, int) and not isinstance(x, bool) and 0 <= x <= 3 for x in (b, t)):
            _fail("bottom and top must be course-edge counts from 0 to 3", path, where,
                  "write bottom = 1 and top = 2 (or shapes = [[1, 2]])")
        shapes = ((b, t),)
    kind = item.get("kind", "face")
    if kind not in KINDS:
        _fail(f"kind {kind!r} is not one of {', '.join(KINDS)}", path, f"{where}.kind",
              "leave kind out for a face stitch")
    colour = item.get("colour", "")
    if not isinstance(colour, str) or not _HEX.fullmatch(colour):
        _fail(f"colour {colour!r} is not #rrggbb", path, f"{where}.colour",
              "write colour = \"#e8e4da\"")
    actions = item.get("actions", "")
    if not isinstance(actions, str) or not re.fullmatch(r"[kpy]*", actions):
        _fail("actions must be a string of k, p and y", path, f"{where}.actions",
              "write actions = \"ky\"")
    if actions and any(t != len(actions) for _, t in shapes):
        _fail(f"actions {actions!r} name {len(actions)} top loops but the shapes have "
              f"{sorted({t for _, t in shapes})}", path, f"{where}.actions",
              "give one action per top course edge")
    stack = item.get("stack", [])
    if stack and (sorted(stack) != list(range(1, len(stack) + 1))
                  or any(b != len(stack) for b, _ in shapes)):
        _fail(f"stack {stack} must order the {sorted({b for b, _ in shapes})} loops below",
              path, f"{where}.stack", "write e.g. stack = [1, 2] for two loops below")
    yarn = item.get("yarn", {})
    if not isinstance(yarn, dict):
        _fail("yarn must be a table", path, f"{where}.yarn", "write yarn = { ... } or leave it out")
    return StitchType(name, shapes, colour.lower(), actions, (0,) * len(actions), tuple(stack),
                      kind, str(item.get("description", "")), yarn, path)


def read_catalog_file(path: str) -> list[StitchType]:
    """The stitch types of one TOML file (ConfigError naming the file, line and entry)."""
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        _fail(f"not valid TOML: {exc}", path, "file", "correct the syntax at the line and column given")
    unknown = set(data) - {"family", "stitch"}
    if unknown:
        _fail(f"unknown top-level key(s) {sorted(unknown)}", path, "file",
              "a catalog file holds family = \"...\" and [[stitch]] tables only")
    entries = data.get("stitch", [])
    if not isinstance(entries, list):
        _fail("stitch must be an array of tables", path, "key stitch", "write [[stitch]] tables")
    return [_parse_entry(item, path, f"stitch[{i}]") for i, item in enumerate(entries)]


def _builtin_folder() -> str:
    return str(resources.files("stitchmesh.stitch_types"))


def _entry_point_folders() -> list[str]:
    out = []
    for ep in entry_points(group=ENTRY_POINT_GROUP):
        value = ep.load()
        value = value() if callable(value) else value
        out.extend([value] if isinstance(value, (str, os.PathLike)) else list(value))
    return [str(v) for v in out]


class Catalog:
    """Stitch types by name, including derived twisted variants."""

    def __init__(self, types: dict[str, StitchType], folders: list[str]) -> None:
        self.types = types
        self.folders = folders

    def __contains__(self, name: str) -> bool:
        return self.find(name) is not None

    def names(self) -> list[str]:
        return sorted(self.types)

    def find(self, name: str) -> StitchType | None:
        """The stitch type called ``name`` (twisted variants derived), or None."""
        if name in self.types:
            return self.types[name]
        m = _TWISTED.fullmatch(name)
        if not m or "_" not in name:
            return None
        letters = re.findall(r"([kpy])(_-?1)?", m.group(2))
        base = self.types.get((m.group(1) or "") + "".join(a for a, _ in letters))
        if base is None or base.actions != "".join(a for a, _ in letters):
            return None
        twists = tuple(0 if not t else int(t[1:]) for _, t in letters)
        return replace(base, name=name, twists=twists)

    def get(self, name: str, path: str | None = None, element: str | None = None) -> StitchType:
        """The stitch type, or a ConfigError with the nearest known names."""
        found = self.find(name)
        if found is None:
            raise ConfigError(f"unknown stitch type {name!r}", path=path, element=element,
                              fix=f"nearest known: {', '.join(self.nearest(name)) or 'none'} "
                                  "(stitchmesh-pattern --list-stitches shows all)")
        return found

    def nearest(self, name: str, n: int = 3) -> list[str]:
        return difflib.get_close_matches(name, self.names(), n=n, cutoff=0.4)

    def colours(self, names: list[str]):
        """(T, 3) uint8 display colours of ``names`` (grey for names the catalog lacks)."""
        import numpy as np

        out = np.full((len(names), 3), 128, dtype=np.uint8)
        for i, n in enumerate(names):
            st = self.find(n)
            if st is not None:
                out[i] = st.rgb()
        return out

    def for_shape(self, bottom: int, top: int) -> list[str]:
        return [s.name for s in self.types.values() if s.fits(bottom, top)]


def check_mesh_types(mesh, catalog: Catalog, path: str | None) -> None:
    """Every face of a stitch mesh has a stitch type the catalog knows, fitting its shape
    (SchemaError naming the face and the type otherwise), so an unknown type is not written on."""
    from stitchmesh.errors import SchemaError

    names = list(mesh.stitch_type_names or [])
    b, t = mesh.face_bottom_count, mesh.face_top_count()
    for code in np.unique(mesh.face_stitch_type):
        name = names[code]
        faces = np.flatnonzero(mesh.face_stitch_type == code)
        st = catalog.find(name)
        if st is None:
            raise SchemaError(f"stitch type {name!r} of face {faces[0]} is not in the stitch-type "
                              f"catalog ({len(faces)} faces have it)", path=path,
                              element=f"/mesh face {faces[0]}",
                              fix="add its definition to a stitch-type folder (the pattern stage's "
                                  "stitch_types, or $STITCHMESH_STITCH_TYPES), or rewrite the file "
                                  "with known types")
        bad = [f for f in faces if not st.fits(int(b[f]), int(t[f]))]
        if bad:
            raise SchemaError(f"stitch type {name!r} does not fit face {bad[0]}, which is "
                              f"{b[bad[0]]}-{t[bad[0]]}", path=path, element=f"/mesh face {bad[0]}",
                              fix=f"give it one of: {', '.join(catalog.for_shape(int(b[bad[0]]), int(t[bad[0]])))}")


def catalog_folders(extra_folders: list[str] | tuple[str, ...] = ()) -> list[str]:
    """The folders the catalog is read from, in order: built-in types, entry points,
    $STITCHMESH_STITCH_TYPES, then ``extra_folders``."""
    env = [p for p in os.environ.get(ENV_VAR, "").split(os.pathsep) if p]
    return [_builtin_folder(), *_entry_point_folders(), *env, *extra_folders]


def catalog_files(extra_folders: list[str] | tuple[str, ...] = ()) -> list[str]:
    """The TOML files the catalog reads (folders that do not exist are left out)."""
    return [os.path.join(folder, entry) for folder in catalog_folders(extra_folders)
            if os.path.isdir(folder) for entry in sorted(os.listdir(folder))
            if entry.endswith(".toml")]


def load_catalog(extra_folders: list[str] | tuple[str, ...] = ()) -> Catalog:
    """Built-in types, then entry points, then $STITCHMESH_STITCH_TYPES, then ``extra_folders``."""
    folders = catalog_folders(extra_folders)
    types: dict[str, StitchType] = {}
    for folder in folders:
        if not os.path.isdir(folder):
            raise ConfigError("stitch-type folder not found", path=folder,
                              fix=f"create it or remove it from {ENV_VAR} / stitch_types")
        for entry in sorted(os.listdir(folder)):
            if entry.endswith(".toml"):
                for st in read_catalog_file(os.path.join(folder, entry)):
                    types[st.name] = st
    return Catalog(types, folders)


def recorded_folders(sf) -> list[str]:
    """The stitch-type folders a stage file records (``stitch_types`` of its stage parameters:
    pattern's, yarn-gen's), those that exist from here (relative to the working folder, where
    make runs), for readers that know no pipeline.toml."""
    folders = sf.stage_parameters.get("stitch_types", []) or []
    return [f for f in folders if isinstance(f, str) and os.path.isdir(f)]


def read_checked(path: str, expect: tuple[str, ...] | None = None,
                 folders: list[str] | tuple[str, ...] = ()):
    """Read and validate a stage file (formats.read_stage_file) and, for a stitch-mesh or
    yarn-model file, check every face's stitch type against the catalog (built-in, entry
    points, $STITCHMESH_STITCH_TYPES, the folders the file records, ``folders``): a type the
    catalog lacks, or one that does not fit its face's shape (``d12k`` on a 1-1 face), is a
    SchemaError naming the face, before the caller writes anything. The reading path of info,
    export, render and the checks."""
    from stitchmesh.formats.hdf5 import read_stage_file

    from stitchmesh.errors import SchemaError

    sf = read_stage_file(path, expect)
    if not sf.mesh.is_stitch_mesh:
        return sf
    try:
        check_mesh_types(sf.mesh, load_catalog([*recorded_folders(sf), *folders]), path)
    except SchemaError as err:
        missing = [f for f in sf.stage_parameters.get("stitch_types", []) or []
                   if isinstance(f, str) and not os.path.isdir(f)]
        if missing:
            err.fix = (f"the file records stitch-type folders not found from here "
                       f"({', '.join(missing)}): run from the folder of its pipeline.toml or "
                       f"name them in ${ENV_VAR}; or {err.fix}")
        raise
    return sf
