"""The tessellate stage's declaration (registered as ``tessellate``)."""

from __future__ import annotations

from stitchmesh.errors import ConfigError
from stitchmesh.stagespec import Parameter, Picture, SideOutput, StageSpec, expect, is_index, \
    unknown_keys

EDGE_KEYS = {"edge", "vertices"}
MAX_N = 100_000


def check_edge_item(item, key: str, path: str, needs_n: bool) -> None:
    """{edge = id} or {vertices = [a, b]}, with n = count when ``needs_n``."""
    example = "{ edge = 12, n = 4 }" if needs_n else "{ edge = 12 }"
    expect(item, dict, key, path, f"a table such as {example}")
    unknown_keys(item, EDGE_KEYS | {"n"} if needs_n else EDGE_KEYS, key + ".", path)
    if ("edge" in item) == ("vertices" in item):
        raise ConfigError("name the edge by exactly one of edge (its id) or vertices (its two "
                          "end vertex ids)", path=path, element=f"key {key}",
                          fix=f"write e.g. {example}")
    if "edge" in item and not is_index(item["edge"]):
        raise ConfigError("edge must be a non-negative edge id", path=path,
                          element=f"key {key}.edge", fix=f"write e.g. {example}")
    if "vertices" in item:
        vs = item["vertices"]
        if not (isinstance(vs, list) and len(vs) == 2 and all(is_index(v) for v in vs)
                and vs[0] != vs[1]):
            raise ConfigError("vertices must be two different vertex ids", path=path,
                              element=f"key {key}.vertices", fix="write vertices = [3, 7]")
    if needs_n:
        if "n" not in item:
            raise ConfigError("an override needs n, the number of stitch edges", path=path,
                              element=f"key {key}.n", fix=f"write e.g. {example}")
        if not (is_index(item["n"]) and 1 <= item["n"] <= MAX_N):
            raise ConfigError(f"n = {item['n']!r} must be a whole number from 1 to {MAX_N}",
                              path=path, element=f"key {key}.n", fix="write e.g. n = 4")


def _edge_list(needs_n: bool):
    def check(items, key: str, path: str) -> None:
        expect(items, list, key, path, "a list of edge tables")
        for i, item in enumerate(items):
            check_edge_item(item, f"{key}[{i}]", path, needs_n)
    return check


MAX_RANGES = 1000
MAX_ROW = 10_000_000


def check_plain_rows(items, key: str, path: str) -> None:
    """[[start, stop], ...]: stitch rows start..stop-1, 0 <= start < stop <= MAX_ROW, at most
    MAX_RANGES of them, in increasing order and apart."""
    example = "plain_rows = [[10, 16]]"
    expect(items, list, key, path, f"a list of [start, stop] stitch rows, e.g. {example}")
    if len(items) > MAX_RANGES:
        raise ConfigError(f"{len(items)} ranges, more than {MAX_RANGES}", path=path,
                          element=f"key {key}", fix="join neighbouring ranges into one")
    stop_before = -1
    for i, item in enumerate(items):
        if not (isinstance(item, list) and len(item) == 2 and all(is_index(v) for v in item)
                and item[0] < item[1] <= MAX_ROW):
            raise ConfigError(f"{item!r} is not a range [start, stop) of stitch rows with "
                              f"0 <= start < stop <= {MAX_ROW:,}", path=path,
                              element=f"key {key}[{i}]", fix=f"write e.g. {example}")
        if item[0] < stop_before:
            raise ConfigError(f"range {item} begins before the range ahead of it ends (at "
                              f"{stop_before})", path=path, element=f"key {key}[{i}]",
                              fix="list the ranges from the lowest up, apart from each other")
        stop_before = item[1]


def _catalog_files(params: dict, base: str) -> list[str]:
    from stitchmesh.catalog import catalog_files     # the stitch-type colours come from it

    return catalog_files()


STAGE = StageSpec(
    name="tessellate",
    summary="turn a labelled mesh into a stitch mesh: every input edge cut into stitch edges, "
            "increases and decreases next to the wale edges",
    paper="4, 4.1, 5.2",
    order=20,
    reads=("labelled-mesh",),
    writes="stitch-mesh",
    main="stitchmesh.stages.tessellate.cli:main",
    command="stitchmesh-tessellate",
    scene_settings=("stitch_size",),
    parameters=(
        Parameter("overrides", [], "tessellation values by edge id or end vertices, e.g. "
                  "[{ edge = 12, n = 4 }, { vertices = [3, 7], n = 6 }]; a wale edge sets its "
                  "whole row", check=_edge_list(True)),
        Parameter("seams", [], "wale edges that take all increases and decreases of their "
                  "faces, e.g. [{ edge = 12 }]", check=_edge_list(False)),
        Parameter("plain_rows", [], "stitch rows [start, stop) (numbered as the pattern "
                  "stage's rows) that keep their stitch count, e.g. [[10, 16]]: the faces there "
                  "take as many stitches on top as on their bottom and the shaping moves to the "
                  "rows outside", check=check_plain_rows),
        Parameter("min_face_area", 0.1, "refuse stitch faces under this fraction of the "
                  "median area of the stitch faces with as many corners (nearly collapsed: "
                  "mesh-relax stalls on them), naming them and their input faces; 0 lets them "
                  "through",
                  kind="float", low=0.0, high=1.0, high_open=True),
        Parameter("max_faces", 5_000_000, "refuse stitch meshes larger than this (checked "
                  "before any work)", kind="int", low=1),
    ),
    views=("", "-edges", "-input"),
    side_outputs=(SideOutput("-error.vtu", "the input faces where the stitch size cannot be "
                             "met, written only when the stage fails", on_failure=True),),
    pictures=(Picture("", "shape", "iso,side,top", "stitch faces by shape (increases, "
                                                    "decreases, row ends)"),),
    depends=_catalog_files,
)
