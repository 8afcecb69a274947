"""The yarn-relax stage's declaration (registered as ``yarn-relax``)."""

from __future__ import annotations

from stitchmesh.stagespec import (HistoryVariable, Parameter, Picture, ReportColumn, SideOutput,
                                  StageSpec)

HISTORY = {
    "wall_time": HistoryVariable("s", "wall-clock time since the run (or its first part) began"),
    "step": HistoryVariable("1", "step number", "i4"),
    "residual": HistoryVariable("1", "RMS force on the constrained motions (dimensionless; "
                                     "lengths in yarn radii)"),
    "energy": HistoryVariable("1", "total energy"),
    "energy_stretch": HistoryVariable("1", "energy of the length springs"),
    "energy_bend": HistoryVariable("1", "bending energy"),
    "energy_contact": HistoryVariable("1", "yarn-yarn contact energy"),
    "energy_patch": HistoryVariable("1", "energy of the shape-preserving patch forces (Eq. 6)"),
    "max_motion": HistoryVariable("1", "largest motion of a control point in the step, in yarn "
                                       "radii"),
    "rms_motion": HistoryVariable("1", "RMS of the control points' motions in the step, in yarn "
                                       "radii (the change of the garment's shape)"),
    "max_proposed_motion": HistoryVariable("1", "largest motion of a control point in the step "
                                                "as the solver proposed it (after tau, before the "
                                                "pull-through cut and the line search), in yarn "
                                                "radii"),
    "rms_proposed_motion": HistoryVariable("1", "RMS of the proposed motions, in yarn radii "
                                                "(what the stopping rule measures)"),
    "quiet_steps": HistoryVariable("1", "steps in a row, this one included, whose proposed "
                                        "motion was under the tolerance (patience of them: "
                                        "converged)", "i4"),
    "rate_limited": HistoryVariable("1", "1 where tau scaled the proposed step down (such a "
                                         "step is not quiet: one point far from rest makes "
                                         "every other point's motion small), else 0", "i4"),
    "cg_iterations": HistoryVariable("1", "conjugate gradient iterations of the step (solver "
                                          "lbfgs: the L-BFGS curvature pairs it used; newton: "
                                          "1, its LU solve)", "i4"),
    "contacts": HistoryVariable("1", "pairs of curve samples in contact", "i4"),
    "length_drift": HistoryVariable("1", "largest relative difference of a segment's length "
                                         "from its rest length"),
    "deepest_penetration": HistoryVariable("1", "1 - the smallest contact distance, in yarn "
                                                "diameters (0: no overlap)"),
    "step_fraction": HistoryVariable("1", "fraction of the solved step taken (pull-through "
                                          "cut times line search)"),
    "pullthrough_candidates": HistoryVariable("1", "segment pairs whose centre lines could meet "
                                                   "in the step", "i4"),
    "pullthrough_tested": HistoryVariable("1", "of them, pairs tested with bounding spheres",
                                          "i4"),
    "pullthrough_skipped": HistoryVariable("1", "of them, pairs skipped: their safe bounds "
                                                "(Eq. 8 to 10) held", "i4"),
    "pullthrough_sphere_tests": HistoryVariable("1", "sphere pairs tested in the step", "i4"),
    "pullthrough_hits": HistoryVariable("1", "segment pairs that would have pulled through",
                                        "i4"),
    "pullthrough_fraction": HistoryVariable("1", "fraction of the step the pull-through "
                                                 "detector allowed (1: not cut)"),
    "seconds_contacts": HistoryVariable("s", "wall-clock time of the step's contact search"),
    "seconds_assembly": HistoryVariable("s", "of its energies, forces and matrices"),
    "seconds_solve": HistoryVariable("s", "of its conjugate gradient solve (lbfgs: the "
                                          "preconditioner's factor and the L-BFGS direction)"),
    "seconds_detection": HistoryVariable("s", "of its pull-through detection"),
    "seconds_line_search": HistoryVariable("s", "of its line search"),
    "damping_scale": HistoryVariable("1", "solver = \"newton\": the Levenberg-Marquardt factor on "
                                          "the mass term of the step (1 elsewhere)"),
}

STAGE = StageSpec(
    name="yarn-relax",
    summary="relax the yarns: stiff length springs, bending and yarn-yarn contact, in "
            "L-BFGS steps (or the paper's heavily damped implicit steps) bounded by tau and "
            "guarded against pull-through, the border loops held by the constraint of Eq. 5",
    paper="6.3",
    order=60,
    reads=("yarn-model",),
    writes="yarn-model",
    main="stitchmesh.stages.yarn_relax.cli:main",
    command="stitchmesh-yarn-relax",
    threads=4,
    memory_mb=4000,
    parameters=(
        Parameter("rest_scale", 1.0, "rest length of every segment, as a fraction of its length "
                  "in the generated yarn (per yarn loop: the loop's length times this)",
                  kind="float", low=0.1, high=2.0),
        Parameter("loop_length", 0.0, "rest length of a yarn loop (0: each loop keeps its "
                  "generated length times rest_scale). Above 0, every segment's rest length "
                  "is scaled by loop_length over the median generated loop length, so the "
                  "median loop rests at this length and the others keep their proportion to "
                  "it (rest_scale must then be 1); set by the scene's yarn.loop_length",
                  kind="float", low=0.0, high=1e6, unit="scene units", yarn="loop_length"),
        Parameter("k_stretch", 100.0, "stiffness of the length springs", kind="float", low=0.0,
                  low_open=True, high=1e8),
        Parameter("k_bend", 1.0, "bending stiffness (isotropic, straight at rest)", kind="float",
                  low=0.0, high=1e8),
        Parameter("k_contact", 10.0, "yarn-yarn contact stiffness (Kaldor et al. 2008; 1 let "
                  "rows of a tube pull through each other, 10 kept their linking numbers)",
                  kind="float", low=0.0, high=1e8),
        Parameter("contact_spacing", 0.75, "contact is integrated along the curves by samples "
                  "this far apart at most (midpoint rule; the generated control points lie 3 to "
                  "10 radii apart, wider than a yarn diameter)", kind="float", low=0.05,
                  high=100.0, unit="yarn radii"),
        Parameter("contact_exclusion", 6.0, "points of one yarn closer than this along it "
                  "(rest length) do not touch each other", kind="float", low=0.0, high=1000.0,
                  unit="yarn radii"),
        Parameter("pullthrough", True, "detect yarn pull-through (section 6.3) and cut a step "
                  "that would make one", kind="bool"),
        Parameter("pullthrough_resolution", 0.02, "bounding spheres smaller than this that still "
                  "meet count as a pull-through (centre lines that close are taken to cross)",
                  kind="float", low=1e-6, high=1.0, unit="yarn radii"),
        Parameter("pullthrough_pairs", "reach", "which segment pairs the detector tests: "
                  "\"reach\" those whose centre lines could meet within the step's motion, "
                  "\"contact\" also every pair in contact at its start (the paper's choice; "
                  "more tests, which the safe bounds then skip)", kind="choice",
                  choices=("reach", "contact")),
        Parameter("safe_bounds", True, "skip the pull-through test of a pair while its control "
                  "points stay within the safe bounds of Eq. 8 to 10 from its last test",
                  kind="bool"),
        Parameter("solver", "lbfgs", "each step's direction: \"implicit\" (the paper's heavily "
                  "damped backward Euler step, solved by conjugate gradients), \"lbfgs\" "
                  "(limited-memory BFGS whose initial inverse Hessian is the preconditioner of "
                  "that step's matrix; no conjugate gradients) or \"newton\" (damped Newton "
                  "steps: the yarn and contact Hessian factored by a sparse LU, patches by their "
                  "diagonal, the damping adapted; for free relaxations). All are bounded by "
                  "tau, cut by the pull-through detector and line-searched", kind="choice",
                  choices=("implicit", "lbfgs", "newton")),
        Parameter("lbfgs_memory", 10, "curvature pairs the L-BFGS direction keeps (solver = "
                  "\"lbfgs\")", kind="int", low=0, high=1000),
        Parameter("step", 30.0, "backward Euler time step h", kind="float", low=0.0,
                  low_open=True, high=1e6),
        Parameter("damping", 1.0, "mass-proportional damping alpha", kind="float", low=0.0,
                  high=1e6),
        Parameter("tau", 0.25, "rate limit: the most any control point moves in one step",
                  kind="float", low=0.0, low_open=True, high=10.0, unit="yarn radii"),
        Parameter("cg_tolerance", 1e-1, "relative residual of each step's conjugate gradient "
                  "solve", kind="float", low=0.0, high=1.0, low_open=True),
        Parameter("cg_max_iterations", 200, "conjugate gradient iterations per step at most",
                  kind="int", low=1, high=100_000),
        Parameter("preconditioner", "yarn", "of the conjugate gradient: \"yarn\" (springs, "
                  "bending and mass exact along each yarn, contact and patches by their diagonal; "
                  "one banded LU per step), \"jacobi\" (the diagonal) or \"none\"",
                  kind="choice", choices=("yarn", "jacobi", "none")),
        Parameter("line_search", True, "halve a step while it would raise the energy",
                  kind="bool"),
        Parameter("border_constraint", True, "hold every border yarn loop's sum of points "
                  "(Eq. 5; only where the mesh has a border)", kind="bool"),
        Parameter("patches", True, "the soft shape-preserving patch forces of Eq. 6 and 7",
                  kind="bool"),
        Parameter("free", False, "relax freely in space, to the fabric's own rest shape: no Eq. 5 "
                  "and no patch forces, whatever border_constraint and patches say (a swatch; a "
                  "garment keeps its shape with both)", kind="bool"),
        Parameter("patch_ring", 1, "a patch holds the yarn loops within this many rings of faces "
                  "of its centre loop's face (tent weights fall off with the ring)", kind="int",
                  low=0, high=8),
        Parameter("k_patch_normal", 1.0, "a patch's stiffness along the surface normal",
                  kind="float", low=0.0, high=1e8),
        Parameter("k_patch_normal_stiff", 10.0, "extra normal stiffness beyond patch_threshold "
                  "(the biphasic stiffness of Eq. 6)", kind="float", low=0.0, high=1e8),
        Parameter("patch_threshold", 0.5, "normal motion of a patch beyond which it stiffens",
                  kind="float", low=0.0, high=1e6, unit="yarn radii"),
        Parameter("k_patch_tangent", 0.1, "a patch's stiffness along the surface",
                  kind="float", low=0.0, high=1e8),
        Parameter("tolerance", 3e-3, "stop when the RMS motion of the control points in a step "
                  "as the solver proposes it (stop_on = \"rms\": the change of the garment's "
                  "shape) or the largest one (\"max\") falls below this", kind="float",
                  low=0.0, low_open=True, unit="yarn radii"),
        Parameter("force_tolerance", 0.0, "and (where above 0) the RMS force on the points (the "
                  "history's residual, energy per yarn radius) falls below this: an equilibrium "
                  "criterion for free relaxations, whose short Newton steps can hide a slow "
                  "roll", kind="float", low=0.0, high=1e6),
        Parameter("patience", 3, "that many steps in a row, none of them scaled down by "
                  "tau or cut by the pull-through detector", kind="int", low=1, high=1000),
        Parameter("stop_on", "rms", "\"rms\" or \"max\" motion of a step", kind="choice",
                  choices=("rms", "max")),
        Parameter("max_steps", 2000, "or after this many steps (reported as not converged)",
                  kind="int", low=1, high=10_000_000),
        Parameter("checkpoint_every", 20, "write a checkpoint every this many steps (0: only "
                  "on a signal)", kind="int", low=0, high=10_000_000),
        Parameter("checkpoint_minutes", 5.0, "and at least this often", kind="float", low=0.0,
                  high=1e6, unit="minutes"),
        Parameter("history", True, "write <output>-history.nc (netCDF, one record per step)",
                  kind="bool"),
    ),
    views=("", ".vtp"),
    side_outputs=(SideOutput("-history.nc", "relaxation history: one record per step (netCDF, "
                             "CF conventions)", when="history"),),
    pictures=(Picture("", "yarn", "iso,front", "the relaxed yarns as tubes"),),
    history=HISTORY,
    report_columns=(ReportColumn("pullthrough_hits", total="pullthrough_hits"),),
    resume_argument="--auto-resume",
)
