"""The toy stage's declaration."""

from stitchmesh.stagespec import Parameter, StageSpec

STAGE = StageSpec(
    name="toy",
    summary="scale a stitch mesh about its centroid (a test plugin)",
    order=45,
    reads=("stitch-mesh",),
    writes="stitch-mesh",
    main="toy_stage.cli:main",
    parameters=(Parameter("scale", 1.0, "scale factor", kind="float", low=0.0, low_open=True,
                          high=100.0),),
    views=("", "-edges", "-input"),
)
