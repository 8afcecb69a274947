"""The label stage's declaration (registered as ``label`` in the ``stitchmesh.stages`` group)."""

from __future__ import annotations

from stitchmesh.errors import ConfigError
from stitchmesh.stagespec import POLYGON_MESH, Parameter, Picture, SideOutput, StageSpec, check_point, \
    expect, is_index, unknown_keys

SEED_KEYS = {"lowest", "point", "vertices", "extent", "per_piece"}
AXES = ("x", "y", "z", "-x", "-y", "-z")


def check_seed(seed, key: str, path: str) -> None:
    """One seed table: exactly one of lowest, point or vertices, with extent and per_piece."""
    expect(seed, dict, key, path, "a table such as { lowest = \"y\" }")
    unknown_keys(seed, SEED_KEYS, key + ".", path)
    kinds = [k for k in ("lowest", "point", "vertices") if k in seed]
    if len(kinds) != 1:
        raise ConfigError("a seed needs exactly one of lowest, point or vertices", path=path,
                          element=f"key {key}", fix="write e.g. { lowest = \"y\" }")
    if "lowest" in seed and seed["lowest"] not in AXES:
        raise ConfigError(f"lowest must be one of {', '.join(AXES)}", path=path,
                          element=f"key {key}.lowest", fix="write lowest = \"y\"")
    if "point" in seed:
        check_point(seed["point"], f"{key}.point", path)
    if "vertices" in seed:
        vs = expect(seed["vertices"], list, f"{key}.vertices", path, "a list of vertex ids")
        if len(vs) < 2 or not all(is_index(v) for v in vs):
            raise ConfigError("vertices must list at least two non-negative vertex ids", path=path,
                              element=f"key {key}.vertices", fix="write vertices = [0, 1, 2]")
    if "extent" in seed and seed["extent"] not in ("side", "loop"):
        raise ConfigError("extent must be \"side\" or \"loop\"", path=path,
                          element=f"key {key}.extent", fix="write extent = \"side\"")
    if "per_piece" in seed:
        expect(seed["per_piece"], bool, f"{key}.per_piece", path, "true or false")


def _check_seeds(seeds, key: str, path: str) -> None:
    expect(seeds, list, key, path, "a list of seed tables")
    if not seeds:
        raise ConfigError("at least one seed is needed", path=path, element=f"key {key}",
                          fix="write seeds = [{ lowest = \"y\" }]")
    for i, seed in enumerate(seeds):
        check_seed(seed, f"{key}[{i}]", path)


def _check_rows(rows, key: str, path: str) -> None:
    expect(rows, list, key, path, "a list of row ids")
    if not all(is_index(r) for r in rows):
        raise ConfigError("flip_rows must list non-negative row ids", path=path,
                          element=f"key {key}", fix="write flip_rows = [3, 4]")


STAGE = StageSpec(
    name="label",
    summary="label every edge of the input mesh wale or course and separate its faces into "
            "knitting rows",
    paper="5.1",
    order=10,
    reads=(POLYGON_MESH,),
    writes="labelled-mesh",
    main="stitchmesh.stages.label.cli:main",
    command="stitchmesh-label",
    scene_settings=("input", "units"),
    parameters=(
        Parameter("seeds", [{"lowest": "y"}],
                  "seed borders: the whole seed border becomes course edges and its faces the "
                  "first row; each is { lowest = AXIS } (\"-y\" for highest; per_piece = true "
                  "picks one on every piece), { point = [x, y, z] } or { vertices = [i, j, ...] }; "
                  "extent = \"side\" cuts a border loop at corners, \"loop\" takes it whole",
                  check=_check_seeds),
        Parameter("corner_angle", 50.0, "turn that ends a border side", kind="float", low=0.0,
                  high=180.0, low_open=True, high_open=True, unit="degrees"),
        Parameter("pair_triangles", True, "merge triangle pairs into quads before labelling",
                  kind="bool"),
        Parameter("auto_flip", True, "flip whole rows to avoid mismatched wale directions "
                  "(paper 4.4)", kind="bool"),
        Parameter("flip_rows", [], "row ids to flip after that", check=_check_rows),
        Parameter("labels_file", "", "edge labels from a file instead (\"v0 v1 wale|course\" per "
                  "line), relative to pipeline.toml", kind="file"),
    ),
    views=("", "-edges"),
    pictures=(Picture("", "row", "iso,front", "the input mesh by knitting row (the labels: "
                      "rows of faces joined by wale edges)"),),
    side_outputs=(SideOutput("-error.vtu", "the faces that could not be labelled (cell array "
                             "offending), written only when the stage fails", on_failure=True),),
    view_color="row",
)
