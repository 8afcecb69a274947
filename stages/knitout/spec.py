"""The knitout stage's declaration (to be registered as ``knitout``)."""

from __future__ import annotations

from stitchmesh.stagespec import Parameter, SideOutput, StageSpec

STAGE = StageSpec(
    name="knitout",
    summary="machine knitting instructions (knitout) for a stitch mesh of a flat piece or a "
            "tube, checked on knitout-interpreter's virtual V-bed machine",
    paper="",
    order=70,
    reads=("stitch-mesh", "yarn-model"),
    writes="stitch-mesh",
    main="stitchmesh.stages.knitout.cli:main",
    command="stitchmesh-knitout",
    threads=1,
    memory_mb=1000,
    default=False,
    parameters=(
        Parameter("width", 540, "needles on each bed of the machine; a piece wider than that "
                  "(a tube at half gauge: twice its half) is refused", kind="int", low=1,
                  high=100000, unit="needles"),
        Parameter("gauge", 15, "needles per inch, written to the program's ;;Gauge header",
                  kind="int", low=1, high=100, unit="needles per inch"),
        Parameter("rack_limit", 2, "the largest racking the machine allows; a transfer that "
                  "needs more is refused (tubes need 2 for their chain bind-off)", kind="int",
                  low=1, high=32, unit="needles"),
        Parameter("carrier", 3, "the yarn carrier (1 to 10), brought in with the "
                  "yarn-inserting hook and taken out with it", kind="int", low=1, high=10),
        Parameter("cast_on", "alternating-tucks", "cast-on method: tucks on every other "
                  "needle, then on the others", kind="choice", choices=("alternating-tucks",)),
        Parameter("bind_off", "chain", "bind-off method: each loop knitted through its head "
                  "and the bind-off loop before it, moved there by transfers", kind="choice",
                  choices=("chain",)),
        Parameter("verify", True, "run the program on knitout-interpreter's virtual machine "
                  "(full validation) and refuse it unless there are no violations and its knit "
                  "graph is ours", kind="bool"),
    ),
    side_outputs=(SideOutput(".k", "the knitout program"),),
)
