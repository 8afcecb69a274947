"""The yarn-gen stage's declaration (registered as ``yarn-gen``)."""

from __future__ import annotations

from stitchmesh.stagespec import Parameter, Picture, SideOutput, StageSpec

STAGE = StageSpec(
    name="yarn-gen",
    summary="yarn curves from a stitch mesh: every face's stitch model embedded on it, chained "
            "into whole yarns, with the cable faces and the border's turns and tied ends",
    paper="4, 4.3-4.5, 6.2",
    order=50,
    reads=("stitch-mesh",),
    writes="yarn-model",
    main="stitchmesh.stages.yarn_gen.cli:main",
    command="stitchmesh-yarn-gen",
    threads=1,
    memory_mb=2000,
    parameters=(
        Parameter("radius", 0.0, "yarn radius; 0: a twelfth of the median course-edge length "
                  "(the proportion of K. Crane's closed-form stockinette); the scene's "
                  "yarn.diameter sets it to half the diameter", kind="float",
                  low=0.0, high=1e6, unit="scene units", yarn="diameter", yarn_factor=0.5),
        Parameter("bcc", False, "also write <output>.bcc (Cem Yuksel's binary curve collection, "
                  "C0 curves)", kind="bool"),
        Parameter("obj", False, "also write <output>.obj (the sampled centre lines as OBJ "
                  "poly-lines)", kind="bool"),
        Parameter("samples", 4, "curve samples per control-point interval in the .vtp view and "
                  "the OBJ lines", kind="int", low=1, high=64),
        Parameter("stitch_types", [], "extra stitch-type folders (TOML files with yarn tables; "
                  "the pattern stage's folders are read too)", kind="folders"),
    ),
    views=("", "-edges", "-input", ".vtp"),
    side_outputs=(SideOutput(".bcc", "the yarns as a BCC file (C0 curves, float32)", when="bcc"),
                  SideOutput(".obj", "the yarns' centre lines as OBJ poly-lines", when="obj")),
    pictures=(Picture("", "yarn", "iso,front", "the yarns as tubes of their radius, one colour "
                      "per yarn"),
              Picture("-stitch", "yarn_stitch", "front", "the yarns coloured by the stitch type "
                      "of their face")),
)
