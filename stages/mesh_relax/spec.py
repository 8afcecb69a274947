"""The mesh-relax stage's declaration (registered as ``mesh-relax``)."""

from __future__ import annotations

import math

from stitchmesh.errors import ConfigError
from stitchmesh.stagespec import (HistoryVariable, Parameter, Picture, ReportColumn, SideOutput,
                                  StageSpec, expect)


def _check_rest_lengths(value, key: str, path: str) -> None:
    r = expect(value, list, key, path, "[] or [course, wale] in scene units")
    if r and not (len(r) == 2 and all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                      and math.isfinite(x) and x > 0 for x in r)):
        raise ConfigError("rest_lengths must be [] or two positive lengths", path=path,
                          element=f"key {key}", fix="write rest_lengths = []")


HISTORY = {
    "wall_time": HistoryVariable("s", "wall-clock time since the first step began"),
    "step": HistoryVariable("1", "step number", "i4"),
    "residual": HistoryVariable("1", "RMS of the filtered force (forces are dimensionless, "
                                     "lengths in stitch sizes)"),
    "energy": HistoryVariable("1", "total energy of the spring model"),
    "max_motion": HistoryVariable("1", "largest vertex motion in the step, in stitch sizes "
                                       "(course rest lengths)"),
    "max_shape_change": HistoryVariable("1", "largest change of an edge length in the step, in "
                                             "stitch sizes"),
    "cg_iterations": HistoryVariable("1", "conjugate gradient iterations of the step", "i4"),
    "cg_residual": HistoryVariable("1", "relative preconditioned residual the conjugate "
                                        "gradient method reached"),
    "step_fraction": HistoryVariable("1", "fraction of the solved step taken (halved until the "
                                          "energy does not grow)"),
    "inverted_faces": HistoryVariable("1", "faces whose normal turned against their normal "
                                           "before relaxing", "i4"),
    "degenerate_faces": HistoryVariable("1", "faces under a tenth of the median face area",
                                        "i4"),
}

STAGE = StageSpec(
    name="mesh-relax",
    summary="relax a stitch mesh on the Catmull-Clark surface of its input mesh with the "
            "stretch, shear and wale-strut springs of the paper",
    paper="6.1",
    order=40,
    reads=("stitch-mesh",),
    writes="stitch-mesh",
    main="stitchmesh.stages.mesh_relax.cli:main",
    command="stitchmesh-mesh-relax",
    threads=4,
    memory_mb=2000,
    parameters=(
        Parameter("levels", 3, "Catmull-Clark levels of the surface the stitches live on",
                  kind="int", low=1, high=6),
        Parameter("alpha", 0.9, "rest lengths from N r_wale r_course = alpha A: underestimates "
                  "them slightly (paper)", kind="float", low=0.0, high=1.0, low_open=True),
        Parameter("aspect", 1.0, "r_wale / r_course (the paper uses 1)", kind="float", low=0.0,
                  low_open=True),
        Parameter("rest_lengths", [], "or [course, wale] in scene units, instead of alpha and "
                  "aspect", check=_check_rest_lengths),
        Parameter("kappa_stretch", 2.0, "Eq. 2, on wale and course edges and sub-quad diagonals",
                  kind="float", low=0.0, low_open=True),
        Parameter("kappa_shear", 0.2, "Eq. 3, at every sub-quad corner", kind="float", low=0.0),
        Parameter("kappa_wale", 2.0, "Eq. 4, wale struts across consecutive rows", kind="float",
                  low=0.0),
        Parameter("kappa_area", 2.0, "inversion barrier on every face corner whose area falls "
                  "below area_threshold of its area before relaxing (constrained runs; 0: off)",
                  kind="float", low=0.0),
        Parameter("area_threshold", 0.5, "corner area, as a fraction of its area before "
                  "relaxing, below which the inversion barrier acts", kind="float", low=0.0,
                  high=1.0, low_open=True, high_open=True),
        Parameter("step", 10.0, "backward Euler time step h", kind="float", low=0.0,
                  low_open=True, unit="stitch sizes"),
        Parameter("cg_tolerance", 0.5, "relative residual of each step's conjugate gradient "
                  "solve (inexact Newton)", kind="float", low=0.0, high=1.0, low_open=True),
        Parameter("cg_max_iterations", 100, "conjugate gradient iterations per step at most",
                  kind="int", low=1, high=100_000),
        Parameter("tolerance", 1e-3, "stop when no edge length changes more than this in a step",
                  kind="float", low=0.0, low_open=True, unit="stitch sizes"),
        Parameter("stop_on", "shape", "\"shape\": the largest edge-length change; \"motion\": "
                  "the largest vertex motion (also turning about a symmetry axis)", kind="choice",
                  choices=("shape", "motion")),
        Parameter("max_steps", 300, "or after this many steps (reported as not converged)",
                  kind="int", low=1, high=1_000_000),
        Parameter("constrained", True, "false: relax freely in space (the natural shape of a "
                  "swatch)", kind="bool"),
        Parameter("history", True, "write <output>-history.nc (netCDF, one record per step)",
                  kind="bool"),
    ),
    views=("", "-edges", "-input"),
    side_outputs=(SideOutput("-history.nc", "convergence history: one record per step "
                             "(netCDF, CF conventions)", when="history"),),
    pictures=(Picture("", "stitch_type", "iso,front", "relaxed stitch mesh by stitch type"),
              Picture("-stretch", "stretch_area", "iso,front", "relaxed stitch mesh by area "
                      "stretch ratio (blue compressed, red stretched)")),
    history=HISTORY,
    report_columns=(ReportColumn("inverted_faces", attribute="inverted_faces"),),
    view_color="stretch_area",
)
