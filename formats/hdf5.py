"""Read and write stage files (HDF5, schema 2.0; 1.x labelled and stitch-mesh files read too). The contract is formats/SCHEMA.md.

Readers check structure (attributes, datasets, dtypes, shapes: metadata only), then semantics,
and refuse another major version. Writers validate first and write atomically.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
from dataclasses import dataclass, field

import h5py
import numpy as np

from stitchmesh import __version__
from stitchmesh.errors import SchemaError
from stitchmesh.formats import validate
from stitchmesh.formats.atomic import write_bytes
from stitchmesh.formats.mesh import KnitMesh, YarnSet
from stitchmesh.formats.schema import (INPUT_MESH_GROUP, KIND_LABELLED, KIND_STITCH, KIND_YARN,
                                       KINDS, MESH_GROUP, POINT_ROLE_NAMES, READABLE_MAJORS,
                                       RECORDED_PARAMETERS, ROOT_ATTRIBUTE_TYPES, SCHEMA_NAME,
                                       SCHEMA_VERSION, UNITS, YARN_ATTRIBUTE_TYPES, YARN_GROUP,
                                       YARN_KIND_NAMES)

# name: (dtype kind(s), trailing shape, length key)
MESH_DATASETS = {
    "vertices": ("f", (3,), "V"),
    "face_offsets": ("iu", (), "F+1"),
    "face_vertices": ("iu", (), "C"),
    "edges": ("iu", (2,), "E"),
    "edge_faces": ("i", (2,), "E"),
    "face_edges": ("iu", (), "C"),
    "edge_label": ("iu", (), "E"),
    "edge_flags": ("iu", (), "E"),
    "face_row": ("iu", (), "F"),
    "face_bottom_count": ("iu", (), "F"),
}
STITCH_DATASETS = {
    "face_stitch_type": ("iu", (), "F"),
    "stitch_type_names": ("O", (), None),
    "face_parent": ("iu", (), "F"),
    "vertex_parent_face": ("iu", (), "V"),
    "vertex_parent_offsets": ("iu", (), "V+1"),
    "vertex_parent_weights": ("f", (), None),
}
OPTIONAL_DATASETS = {
    "edge_cable_shift": ("i", (), "E"),
    "edge_cable_order": ("iu", (), "E"),
    "edge_parent_edge": ("i", (), "E"),
    "edge_tessellation": ("iu", (), "E"),
    "stitch_type_colours": ("u", (3,), None),
    "face_stretch_area": ("f", (), "F"),
    "face_stretch_course": ("f", (), "F"),
    "face_stretch_wale": ("f", (), "F"),
}
YARN_DATASETS = {
    "point_position": ("f", (3,), "P"),
    "point_radius": ("f", (), "P"),
    "point_face": ("i", (), "P"),
    "point_weight_offsets": ("iu", (), "P+1"),
    "point_weights": ("f", (), None),
    "point_offset": ("f", (), "P"),
    "point_loop": ("iu", (), "P"),
    "point_role": ("iu", (), "P"),
    "yarn_offsets": ("iu", (), "Y+1"),
    "yarn_closed": ("biu", (), "Y"),
    "yarn_kind": ("iu", (), "Y"),
    "yarn_row": ("iu", (), "Y"),
}
DTYPES = {
    "vertices": np.float64, "face_offsets": np.int64, "face_vertices": np.int64,
    "edges": np.int64, "edge_faces": np.int64, "face_edges": np.int64, "edge_label": np.int8,
    "edge_flags": np.uint8, "face_row": np.int32, "face_bottom_count": np.int32,
    "face_stitch_type": np.int16, "face_parent": np.int64, "vertex_parent_face": np.int64,
    "vertex_parent_offsets": np.int64, "vertex_parent_weights": np.float64,
    "edge_cable_shift": np.int8, "edge_cable_order": np.int8,
    "edge_parent_edge": np.int64, "edge_tessellation": np.int32,
    "stitch_type_colours": np.uint8, "face_stretch_area": np.float64,
    "face_stretch_course": np.float64, "face_stretch_wale": np.float64,
    "point_position": np.float64, "point_radius": np.float64, "point_face": np.int64,
    "point_weight_offsets": np.int64, "point_weights": np.float64, "point_offset": np.float64,
    "point_loop": np.int64, "point_role": np.int8, "yarn_offsets": np.int64,
    "yarn_closed": np.uint8, "yarn_kind": np.int8, "yarn_row": np.int32,
}
ROOT_ATTRIBUTES = tuple(k for k, (_, required) in ROOT_ATTRIBUTE_TYPES.items() if required)
FLAG_FIXES = {
    "vertex_parent_exact": "write 1 when the vertices are rebuilt by their mean value "
                           "coordinates, 0 when the stage moved them",
    "yarn_embedding_exact": "write 1 when every control point is where its embedding puts it",
}
PARAMETERS_FIX = "write the parameters the stage ran with as a JSON object"


@dataclass
class StageFile:
    """A whole stage file: root attributes, the mesh, and what the kind adds."""

    kind: str
    mesh: KnitMesh
    attrs: dict = field(default_factory=dict)
    input_mesh: KnitMesh | None = None
    yarns: YarnSet | None = None

    @property
    def stage_parameters(self) -> dict:
        return json.loads(self.attrs.get("stage_parameters", "{}"))


def _decode(value, where: str = "", path: str | None = None):
    if isinstance(value, bytes):
        try:
            return value.decode("utf-8")
        except UnicodeDecodeError:
            raise SchemaError("the text is not UTF-8", path=path, element=where,
                              fix=validate.REWRITE) from None
    if isinstance(value, np.generic):
        return value.item()
    return value


def _plain(value, where: str, path: str | None):
    """An attribute the schema does not define, as plain Python (lists for arrays), so that
    summaries print it; its content is the writer's own."""
    if isinstance(value, np.ndarray):
        return [_plain(v, where, path) for v in value.tolist()] if value.ndim else \
            _plain(value[()], where, path)
    if isinstance(value, list):
        return [_plain(v, where, path) for v in value]
    value = _decode(value, where, path)
    return value if isinstance(value, (str, int, float, bool)) or value is None else str(value)


def _describe(value) -> str:
    """What an attribute holds, for a refusal: ``an array of shape (2,) (<U10)``, ``float 3.5``."""
    if isinstance(value, np.ndarray):
        return f"an array of shape {value.shape} ({value.dtype})"
    if isinstance(value, (bool, np.bool_)):
        return f"the boolean {bool(value)}"
    if isinstance(value, (str, bytes)):
        text = repr(value)
        return f"the string {text[:60]}{'...' if len(text) > 60 else ''}"
    if isinstance(value, (int, float, np.number)):
        return f"{type(value).__name__} {value!r}"
    return f"a {type(value).__name__}"


def attribute_value(value, kind: str, path: str | None, where: str, fix: str = validate.REWRITE):
    """The value of an attribute the schema defines, checked against its type (schema
    ROOT_ATTRIBUTE_TYPES: text, json, flag, names) and decoded; SchemaError naming ``where``
    otherwise."""
    if kind in ("text", "json"):
        if isinstance(value, bytes):
            value = _decode(value, where, path)
        if not isinstance(value, str):
            raise SchemaError(f"expected a string, found {_describe(value)}", path=path,
                              element=where, fix=fix)
        return str(value)
    if kind == "flag":
        if (isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer))
                or value not in (0, 1)):
            raise SchemaError(f"expected an integer 0 or 1, found {_describe(value)}", path=path,
                              element=where, fix=fix)
        return int(value)
    if kind == "names":
        if not (isinstance(value, np.ndarray) and value.ndim == 1) and not isinstance(value, list):
            raise SchemaError(f"expected a 1-D array of names, found {_describe(value)}",
                              path=path, element=where, fix=fix)
        names = [_decode(v, where, path) for v in list(value)]
        if not all(isinstance(n, str) for n in names):
            raise SchemaError(f"expected a 1-D array of names, found {_describe(value)}",
                              path=path, element=where, fix=fix)
        return names
    raise ValueError(f"unknown attribute type {kind!r}")


def read_attributes(obj, table: dict, path: str, label: str,
                    only: tuple[str, ...] | None = None) -> dict:
    """Every attribute of ``obj`` (a file or group), or those named in ``only``: those
    ``table`` defines checked against their types, the others as plain Python. ``label``: ``/``
    or the group's name."""
    out = {}
    for key in obj.attrs if only is None else [k for k in only if k in obj.attrs]:
        where = f"{label} attribute {key}"
        try:
            value = obj.attrs[key]
        except (OSError, TypeError, ValueError) as exc:
            raise SchemaError(f"cannot read the attribute ({exc})", path=path, element=where,
                              fix=validate.REWRITE) from None
        if key in table:
            out[key] = attribute_value(value, table[key][0], path, where,
                                       FLAG_FIXES.get(key, validate.REWRITE))
        else:
            out[key] = _plain(value, where, path)
    return out


def _check_group_structure(grp: h5py.Group, spec: dict, path: str, sizes: dict,
                           required: bool = True) -> None:
    for name, (kinds, trailing, length) in spec.items():
        where = f"{grp.name}/{name}"
        if name not in grp:
            if required:
                raise SchemaError("required dataset is missing", path=path, element=where,
                                  fix=validate.REWRITE)
            continue
        ds = grp[name]
        if not isinstance(ds, h5py.Dataset):
            raise SchemaError("expected a dataset, found a group", path=path, element=where,
                              fix=validate.REWRITE)
        if ds.dtype.kind not in kinds and not (kinds == "O" and h5py.check_string_dtype(ds.dtype)):
            raise SchemaError(f"dtype {ds.dtype} is not allowed here (kind {kinds!r})", path=path,
                              element=where, fix=validate.REWRITE)
        if ds.shape[1:] != trailing or len(ds.shape) != 1 + len(trailing):
            raise SchemaError(f"shape {ds.shape} should be (n{''.join(', ' + str(t) for t in trailing)})",
                              path=path, element=where, fix=validate.REWRITE)
        if length is None:
            continue
        base, plus = (length[:-2], 1) if length.endswith("+1") else (length, 0)
        n = ds.shape[0] - plus
        if base in sizes and sizes[base] != n:
            raise SchemaError(f"length {ds.shape[0]} disagrees with other datasets "
                              f"({base} = {sizes[base]})", path=path, element=where,
                              fix=validate.REWRITE)
        sizes[base] = n


def _read_array(grp: h5py.Group, name: str, path: str) -> np.ndarray:
    try:
        return np.asarray(grp[name][()], dtype=DTYPES[name])
    except (OSError, ValueError, KeyError) as exc:
        raise SchemaError(f"cannot read the dataset ({exc}); the file is truncated or corrupt",
                          path=path, element=f"{grp.name}/{name}",
                          fix="rerun the stage that wrote it") from None


def _read_mesh(grp: h5py.Group, path: str, stitch: bool) -> KnitMesh:
    sizes: dict = {}
    _check_group_structure(grp, MESH_DATASETS, path, sizes)
    if stitch:
        _check_group_structure(grp, STITCH_DATASETS, path, sizes)
    _check_group_structure(grp, OPTIONAL_DATASETS, path, sizes, required=False)
    values = {name: _read_array(grp, name, path) for name in MESH_DATASETS}
    if stitch:
        for name in STITCH_DATASETS:
            if name == "stitch_type_names":
                values[name] = [_decode(s, f"{grp.name}/{name}", path) for s in grp[name][()]]
            else:
                values[name] = _read_array(grp, name, path)
    for name in OPTIONAL_DATASETS:
        if name in grp:
            values[name] = _read_array(grp, name, path)
    return KnitMesh(**values)


def _read_yarns(grp: h5py.Group, path: str) -> YarnSet:
    _check_group_structure(grp, YARN_DATASETS, path, {})
    values = {name: _read_array(grp, name, path) for name in YARN_DATASETS}
    values["yarn_closed"] = values["yarn_closed"].astype(bool)
    attrs = read_attributes(grp, YARN_ATTRIBUTE_TYPES, path, grp.name)
    for name, (_, required) in YARN_ATTRIBUTE_TYPES.items():
        if required and name not in attrs:
            raise SchemaError("required attribute is missing", path=path,
                              element=f"{grp.name} attribute {name}", fix=validate.REWRITE)
    for name, expected in (("yarn_kind_names", YARN_KIND_NAMES),
                           ("point_role_names", POINT_ROLE_NAMES)):
        if attrs[name] != list(expected):
            raise SchemaError(f"attribute {name} is {attrs[name]!r}, expected {list(expected)}",
                              path=path, element=f"{grp.name} attribute {name}",
                              fix=validate.REWRITE)
    if attrs["curve"] != "catmull-rom-uniform":
        raise SchemaError("attribute curve must be \"catmull-rom-uniform\"", path=path,
                          element=f"{grp.name} attribute curve", fix=validate.REWRITE)
    return YarnSet(**values)


def parse_version(text: str, path: str) -> tuple[int, int, int]:
    try:
        major, minor, patch = (int(x) for x in str(text).split("."))
    except ValueError:
        raise SchemaError(f"schema_version {text!r} is not MAJOR.MINOR.PATCH", path=path,
                          element="/ attribute schema_version", fix=validate.REWRITE) from None
    return major, minor, patch


def read_stage_file(path: str, expect: tuple[str, ...] | None = None) -> StageFile:
    """Read and validate a stage file; ``expect`` lists the kinds the caller accepts."""
    if not os.path.exists(path):
        raise SchemaError("file not found", path=path,
                          fix="build it first (make) or check the path")
    try:
        fh = h5py.File(path, "r")
    except OSError as exc:
        raise SchemaError(f"not a readable HDF5 file, truncated or corrupt ({exc})", path=path,
                          fix="rerun the stage that wrote it; a finished stage never leaves a "
                              "partial file, so this one was cut short or damaged") from None
    with fh:
        # is it ours at all? (the schema attribute alone, before any other is looked at)
        schema = read_attributes(fh, ROOT_ATTRIBUTE_TYPES, path, "/", only=("schema",))
        if schema.get("schema") != SCHEMA_NAME:
            raise SchemaError(f"not a stitchmesh file (root attribute schema is "
                              f"{schema.get('schema')!r})", path=path,
                              element="/ attribute schema",
                              fix="pass a file written by a stitchmesh stage")
        attrs = read_attributes(fh, ROOT_ATTRIBUTE_TYPES, path, "/")
        major, minor, _ = parse_version(attrs.get("schema_version", ""), path)
        if major not in READABLE_MAJORS:
            raise SchemaError(f"schema version {attrs['schema_version']} has major version "
                              f"{major}; this stitchmesh ({__version__}) reads "
                              f"{' and '.join(f'{m}.x' for m in READABLE_MAJORS)} only",
                              path=path, element="/ attribute schema_version",
                              fix=f"use a stitchmesh release that reads schema {major}.x, or "
                                  f"rebuild the file with this one")
        for key in ROOT_ATTRIBUTES:
            if key not in attrs:
                raise SchemaError("required root attribute is missing", path=path,
                                  element=f"/ attribute {key}", fix=validate.REWRITE)
        check_root_attributes(attrs, path)
        kind = attrs["kind"]
        if kind not in KINDS:
            raise SchemaError(f"unknown kind {kind!r} (known: {', '.join(KINDS)})", path=path,
                              element="/ attribute kind", fix=validate.REWRITE)
        if kind == KIND_YARN and major < 2:
            raise SchemaError(f"a yarn-model file of schema {attrs['schema_version']}: its /yarns "
                              "group lacks the 2.0 embedding (faces, weights, offsets, loops)",
                              path=path, element="/ attribute schema_version",
                              fix="run yarn-gen of this stitchmesh on its stitch mesh again")
        if expect and kind not in expect:
            raise SchemaError(f"this is a {kind} file; expected {' or '.join(expect)}", path=path,
                              element="/ attribute kind",
                              fix="pass the output of the stage that comes before this one")
        if MESH_GROUP not in fh:
            raise SchemaError("required group is missing", path=path, element=f"/{MESH_GROUP}",
                              fix=validate.REWRITE)
        stitch = kind in (KIND_STITCH, KIND_YARN)
        mesh = _read_mesh(fh[MESH_GROUP], path, stitch)
        input_mesh = None
        if stitch:
            if INPUT_MESH_GROUP not in fh:
                raise SchemaError("required group is missing", path=path,
                                  element=f"/{INPUT_MESH_GROUP}", fix=validate.REWRITE)
            input_mesh = _read_mesh(fh[INPUT_MESH_GROUP], path, stitch=False)
        yarns = None
        if kind == KIND_YARN:
            if YARN_GROUP not in fh:
                raise SchemaError("required group is missing", path=path,
                                  element=f"/{YARN_GROUP}", fix=validate.REWRITE)
            yarns = _read_yarns(fh[YARN_GROUP], path)
    result = StageFile(kind, mesh, attrs, input_mesh, yarns)
    validate_stage_file(result, path)
    return result


def vertex_parent_exact(attrs: dict) -> bool:
    """Whether the vertices are rebuilt by their mean value coordinates: the root attribute
    vertex_parent_exact (1.4), or for older files every stage but mesh-relax."""
    if "vertex_parent_exact" in attrs:
        return bool(attrs["vertex_parent_exact"])
    return attrs.get("stage") != "mesh-relax"


def check_root_attributes(attrs: dict, path: str | None) -> None:
    """Root attributes that later stages read: every attribute the schema defines of its type
    (ROOT_ATTRIBUTE_TYPES), parameters as a JSON object whose keys that readers use are of
    their type (RECORDED_PARAMETERS), known units."""
    for key, (kind, _) in ROOT_ATTRIBUTE_TYPES.items():
        if key in attrs:
            attribute_value(attrs[key], kind, path, f"/ attribute {key}",
                            FLAG_FIXES.get(key, validate.REWRITE))
    params = parse_parameters(attrs.get("stage_parameters", "{}"), path)
    check_recorded_parameters(params, path)
    if attrs.get("units", "unitless") not in UNITS:
        raise SchemaError(f"unknown units {attrs.get('units')!r}", path=path,
                          element="/ attribute units", fix=f"use one of {', '.join(UNITS)}")


def parse_parameters(text, path: str | None) -> dict:
    """The root attribute stage_parameters as a dict (SchemaError unless a JSON object)."""
    where = "/ attribute stage_parameters"
    text = attribute_value(text, "json", path, where)
    try:
        params = json.loads(text)
    except RecursionError:
        raise SchemaError("stage_parameters nests too deep", path=path, element=where,
                          fix=PARAMETERS_FIX) from None
    except ValueError as exc:
        raise SchemaError(f"stage_parameters is not JSON ({exc})", path=path, element=where,
                          fix=PARAMETERS_FIX) from None
    if not isinstance(params, dict):
        raise SchemaError("stage_parameters is not a JSON object", path=path, element=where,
                          fix=PARAMETERS_FIX)
    return params


def check_recorded_parameters(params: dict, path: str | None) -> None:
    """The keys of stage_parameters that readers use (RECORDED_PARAMETERS) are of their type:
    an integer in range (a bool, text, null or 1e999 is not), a list of folder names."""
    for key, (kind, low, high) in RECORDED_PARAMETERS.items():
        if key not in params:
            continue
        value = params[key]
        if kind == "int":
            ok = (isinstance(value, int) and not isinstance(value, bool)
                  and low <= value <= high)
            need = f"an integer from {low} to {high}"
        else:
            ok = isinstance(value, list) and all(isinstance(v, str) for v in value)
            need = "a list of folder names"
        if not ok:
            shown = json.dumps(value)
            shown = shown if len(shown) <= 40 else shown[:40] + "..."
            raise SchemaError(f"stage_parameters key {key!r} is {shown}; readers need {need}",
                              path=path, element="/ attribute stage_parameters",
                              fix=f"write {key} as {need} (or rerun the stage that wrote it)")


def validate_stage_file(sf: StageFile, path: str | None = None) -> None:
    """Semantic checks of every group the kind requires."""
    check_root_attributes(sf.attrs, path)
    validate.check_mesh(sf.mesh, path, MESH_GROUP)
    if sf.kind in (KIND_STITCH, KIND_YARN):
        validate.check_mesh(sf.input_mesh, path, INPUT_MESH_GROUP)
        validate.check_stitch_fields(sf.mesh, path, MESH_GROUP, sf.input_mesh.n_faces,
                                     sf.input_mesh.face_sizes())
        validate.check_tessellation_fields(sf.mesh, sf.input_mesh, path)
        if vertex_parent_exact(sf.attrs):
            validate.check_rebuilt_from_input(sf.mesh, sf.input_mesh, path)
    if sf.kind == KIND_YARN:
        validate.check_yarns(sf.yarns, sf.mesh, path, exact=yarn_embedding_exact(sf.attrs))


def yarn_embedding_exact(attrs: dict) -> bool:
    """Whether every control point sits where its face, weights and offset put it (root
    attribute yarn_embedding_exact, 2.0: yarn-gen writes 1, a stage that moves yarns 0)."""
    return bool(attrs.get("yarn_embedding_exact", 0))


def _write_array(grp: h5py.Group, name: str, value) -> None:
    if name == "stitch_type_names":
        grp.create_dataset(name, data=np.array(value, dtype=object),
                           dtype=h5py.string_dtype("utf-8"))
        return
    arr = np.ascontiguousarray(value, dtype=DTYPES[name])
    if arr.size >= 4096:
        grp.create_dataset(name, data=arr, compression="gzip", compression_opts=4, shuffle=True)
    else:
        grp.create_dataset(name, data=arr)


def _write_mesh(grp: h5py.Group, mesh: KnitMesh) -> None:
    for name, value in mesh.array_items():
        _write_array(grp, name, value)


def created_time() -> str:
    """Now in UTC, ISO 8601; or $SOURCE_DATE_EPOCH where set (reproducible builds: two runs
    of the same stage then write the same bytes)."""
    epoch = os.environ.get("SOURCE_DATE_EPOCH", "")
    when = (_dt.datetime.fromtimestamp(int(epoch), _dt.timezone.utc) if epoch.isdigit()
            and len(epoch) <= 12 else _dt.datetime.now(_dt.timezone.utc))
    return when.isoformat(timespec="seconds")


def provenance(stage: str, parameters: dict, source: str, units: str, scene: str = "",
               source_sha256: str = "", vertices_exact: bool = True) -> dict:
    """Root attributes for a file written by ``stage``; vertices_exact: False for a stage that
    moves stitch vertices away from where their mean value coordinates put them."""
    return {
        "vertex_parent_exact": np.int32(vertices_exact),
        "stage": stage,
        "stage_parameters": json.dumps(parameters, sort_keys=True),
        "input": source,
        "input_sha256": source_sha256,
        "created": created_time(),
        "software": f"stitchmesh {__version__}",
        "units": units,
        "scene": scene,
    }


def write_stage_file(path: str, sf: StageFile) -> None:
    """Validate, then write atomically (HDF5 1.8-compatible layout, gzip + shuffle)."""
    validate_stage_file(sf, path)
    attrs = dict(sf.attrs)
    attrs.update({"schema": SCHEMA_NAME, "schema_version": SCHEMA_VERSION, "kind": sf.kind})
    for key in ROOT_ATTRIBUTES:
        if key not in attrs:
            raise ValueError(f"stage file attribute {key!r} not set")
    write_hdf5(path, lambda fh: _fill_stage_file(fh, sf, attrs))


def _fill_stage_file(fh: h5py.File, sf: StageFile, attrs: dict) -> None:
    for key, value in attrs.items():
        fh.attrs[key] = value
    _write_mesh(fh.create_group(MESH_GROUP), sf.mesh)
    if sf.input_mesh is not None:
        _write_mesh(fh.create_group(INPUT_MESH_GROUP), sf.input_mesh)
    if sf.yarns is not None:
        g = fh.create_group(YARN_GROUP)
        g.attrs["curve"] = "catmull-rom-uniform"
        g.attrs["yarn_kind_names"] = np.array(YARN_KIND_NAMES, dtype=h5py.string_dtype("utf-8"))
        g.attrs["point_role_names"] = np.array(POINT_ROLE_NAMES, dtype=h5py.string_dtype("utf-8"))
        for name in YARN_DATASETS:
            _write_array(g, name, getattr(sf.yarns, name))


def hdf5_image(fill) -> bytes:
    """The bytes of an HDF5 file that ``fill(h5py.File)`` writes, built in memory (the core
    driver, no backing store) with the HDF5 1.8-compatible layout; the same bytes as the file
    h5py would write on disk."""
    import uuid

    fh = h5py.File(f"stitchmesh-{uuid.uuid4().hex}.h5", "w", driver="core", backing_store=False,
                   block_size=1 << 20, libver=("earliest", "v110"))
    try:
        fill(fh)
        fh.flush()
        return fh.id.get_file_image()
    finally:
        fh.close()


def write_hdf5(path: str, fill) -> None:
    """Write the HDF5 file that ``fill(h5py.File)`` makes to ``path`` atomically: built in
    memory, then written with plain os writes, so a full disk is a clean DiskFullError (exit 2,
    nothing left) and never a failure inside HDF5's own file I/O (which crashed h5py)."""
    write_bytes(path, hdf5_image(fill))


def file_sha256(path: str) -> str:
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


__all__ = ["StageFile", "read_stage_file", "write_stage_file", "provenance", "file_sha256",
           "KIND_LABELLED", "KIND_STITCH", "KIND_YARN"]
