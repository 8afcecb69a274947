"""Small swatches made into yarn by the stage kernels, and their relaxation, for the
yarn-relax and pull-through tests."""

from __future__ import annotations

import numpy as np

from stitchmesh.numerics import yarn_energy as ye
from stitchmesh.registry import stage_defaults
from stitchmesh.stages.yarn_relax.kernel import Constraint, border_groups, relax


def swatch(pattern: str | None, generator: str, **kw):
    """A small swatch made into yarn by the stage kernels: (yarns, stitch mesh)."""
    from stitchmesh.catalog import load_catalog
    from stitchmesh.numerics import generators
    from stitchmesh.stages.label.kernel import label_mesh
    from stitchmesh.stages.pattern.kernel import run_edits
    from stitchmesh.stages.pattern.library import PatternLibrary
    from stitchmesh.stages.tessellate.kernel import tessellate
    from stitchmesh.stages.yarn_gen.cli import auto_radius
    from stitchmesh.stages.yarn_gen.kernel import face_models, generate

    v, o, c = generators.GENERATORS[generator](**kw)
    lm = label_mesh(v, o, c, stage_defaults("label")).mesh
    res = tessellate(lm, (0.005, 0.004), stage_defaults("tessellate"))
    mesh = res.mesh
    cat = load_catalog()
    if pattern:
        mesh = run_edits(mesh, res.input_mesh, [{"op": "pattern", "pattern": pattern,
                                                 "tiling": "partial"}], cat,
                         PatternLibrary(cat)).mesh
    models, fm = face_models(mesh, cat)
    return generate(mesh, models, fm, auto_radius(mesh)), mesh


def relax_swatch(y, mesh, on_step=None, **settings):
    """Relax a swatch's yarns with the defaults changed by ``settings``: (result,
    topology)."""
    from stitchmesh.stages.yarn_relax.cli import make_shape

    X = y.point_position / float(np.median(y.point_radius))
    p = dict(stage_defaults("yarn-relax"), **settings)
    topo = ye.topology(y.yarn_offsets, y.yarn_closed, X, p["rest_scale"])
    border = np.unique(mesh.edge_faces[mesh.edge_faces[:, 1] < 0, 0])
    c = Constraint(border_groups(y.point_loop, y.point_face, border) if len(border) else [])
    return relax(X, topo, p, c, on_step=on_step, shape=make_shape(y, mesh, X, p)), topo
