"""The remesh stage's declaration (registered as ``remesh`` in the ``stitchmesh.stages`` group)."""

from __future__ import annotations

from stitchmesh.errors import ConfigError
from stitchmesh.stagespec import POLYGON_MESH, Parameter, Picture, SideOutput, StageSpec, expect
from stitchmesh.stages.remesh.seeds import check_seeds

MAX_FACE_STITCHES = 64


def _check_face_stitches(value, key: str, path: str) -> None:
    expect(value, list, key, path, "[stitches across, stitch rows]")
    if len(value) != 2 or not all(isinstance(v, int) and not isinstance(v, bool)
                                  and 1 <= v <= MAX_FACE_STITCHES for v in value):
        raise ConfigError(f"face_stitches must be two whole numbers from 1 to "
                          f"{MAX_FACE_STITCHES}", path=path, element=f"key {key}",
                          fix="write face_stitches = [4, 3]")


STAGE = StageSpec(
    name="remesh",
    summary="remesh any manifold polygon mesh into knitting rows along a time function (in "
            "place of label)",
    paper="5.1, 8",
    order=5,
    reads=(POLYGON_MESH,),
    writes="labelled-mesh",
    main="stitchmesh.stages.remesh.cli:main",
    command="stitchmesh-remesh",
    threads=1,
    memory_mb=1500,
    scene_settings=("input", "units", "stitch_size"),
    default=False,
    parameters=(
        Parameter("seeds", [{"lowest": "y"}],
                  "where the knitting starts: { lowest = AXIS } (the border loop of each piece "
                  "lowest along AXIS, \"-y\" for highest; a closed piece starts at its lowest "
                  "vertex, or the centre of its lowest flat cap), { point = [x, y, z] } (the "
                  "nearest border loop; on a closed piece the nearest vertex) or "
                  "{ vertices = [i, ...] } (input vertex ids); extent = \"side\" in a lowest "
                  "or point seed takes one side of the border (between corners that turn by "
                  "more than corner_angle), as a flat piece is cast on along its bottom edge; "
                  "time = T in any seed (scene units, default 0) gives the time function the "
                  "value T there: it is the least over the seeds of time + distance (a sweater "
                  "seeded at its hem and cuffs knits its sleeves round the arms)",
                  check=check_seeds),
        Parameter("corner_angle", 50.0, "degrees of turn that end a border side (seeds with "
                  "extent = \"side\")", kind="float", low=0.0, high=180.0),
        Parameter("face_stitches", [4, 3], "size of a face of the labelled mesh: stitches "
                  "across (course direction), stitch rows up (wale direction); course lines lie "
                  "this many wale heights apart", check=_check_face_stitches),
        Parameter("smoothing", 1.0, "heat method time step, in squared mean edge lengths: "
                  "larger gives a smoother time function and rounder rows", kind="float",
                  low=0.01, high=1000.0),
        Parameter("refine", 2.0, "the input's edges longer than a face / refine are split at "
                  "their midpoints until none is left (refused, naming the largest value that fits, "
                  "where the result could pass 1,000,000 triangles)", kind="float", low=1.0,
                  high=50.0),
    ),
    views=("", "-edges"),
    pictures=(Picture("", "row", "iso,front", "the remeshed (labelled) mesh by knitting row"),),
    side_outputs=(SideOutput("-error.vtu", "the input faces where no rows could be made (cell "
                             "array offending), written only when the stage fails",
                             on_failure=True),),
    view_color="row",
)
